//! Bearer-token access control: a tonic interceptor in front of the
//! Simulator and reflection services (the health service stays open, so that
//! probes need no secret). A request without `authorization: Bearer <token>`
//! metadata, or with no configured token, gets UNAUTHENTICATED. Tokens are
//! compared in constant time (their length aside) with [`subtle`].
//!
//! Each token names a [`Tenant`]: the sessions it creates are its own (only
//! it lists them), optionally under quotas; an admin token lists and closes
//! every session. An open server has one unnamed tenant. The interceptor
//! puts the caller's tenant into the request's extensions.

use std::sync::Arc;

use subtle::{Choice, ConstantTimeEq};
use tonic::{Request, Status};

use crate::error::{Error, Reason};

fn unauthenticated(message: &str) -> Status {
    Error::refused(Reason::Unauthenticated, message).into()
}

/// A bearer token the server accepts; its `Debug` never shows it.
#[derive(Clone, PartialEq, Eq)]
pub struct BearerToken(Arc<str>);

impl std::fmt::Debug for BearerToken {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("BearerToken(<redacted>)")
    }
}

impl BearerToken {
    /// A token: 1 to 4096 visible ASCII characters (what fits an HTTP/2
    /// header value after `Bearer `). Surrounding whitespace, e.g. the
    /// newline ending a token file, is trimmed.
    pub fn new(token: &str) -> Result<Self, String> {
        let t = token.trim();
        if t.is_empty() {
            return Err("the token is empty".into());
        }
        if t.len() > 4096 {
            return Err("the token is longer than 4096 characters".into());
        }
        if let Some(c) = t.chars().find(|c| !c.is_ascii_graphic()) {
            return Err(format!(
                "the token holds {c:?}: only visible ASCII characters are allowed"
            ));
        }
        Ok(Self(t.into()))
    }

    /// The token's text.
    pub fn expose(&self) -> &str {
        &self.0
    }
}

/// True when `given` equals `expected`; the time taken depends only on
/// `expected`'s length, never on where the two differ.
pub fn constant_time_eq(given: &[u8], expected: &[u8]) -> bool {
    let mut same = (given.len() as u64).ct_eq(&(expected.len() as u64));
    for (i, e) in expected.iter().enumerate() {
        let g = given.get(i).copied().unwrap_or(!*e);
        same &= g.ct_eq(e);
    }
    bool::from(same & Choice::from(1))
}

/// Who a caller is: the tenant its bearer token names.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Tenant {
    /// The tenant's name ("" on an open server).
    pub name: Arc<str>,
    /// Lists and closes every tenant's sessions.
    pub admin: bool,
    /// Live sessions this tenant may hold at most (`None`: the server's caps only).
    pub max_sessions: Option<usize>,
    /// Worlds over this tenant's live sessions at most.
    pub max_worlds: Option<usize>,
    /// Work units ([`uavsim::TickCost`]) of one step of each of this
    /// tenant's live sessions, summed, at most: a bound on its CPU.
    pub max_cost: Option<u64>,
}

/// A token and the tenant it names.
#[derive(Clone, Debug)]
pub struct TenantToken {
    /// The bearer token.
    pub token: BearerToken,
    /// Its tenant.
    pub tenant: Tenant,
}

/// The name of the tenant `--admin-token` makes; no tenants-file line may
/// take it, so that tenant's sessions and quota are nobody else's.
pub const ADMIN_TENANT: &str = "admin";

impl TenantToken {
    /// Parses one line of a tenants file: `NAME TOKEN [max_sessions=N]
    /// [max_worlds=N] [max_cost=N] [admin]`. Every field is whole (a `#`
    /// inside one is part of it); the name [`ADMIN_TENANT`] is refused.
    pub fn parse_line(line: &str) -> Result<Self, String> {
        let mut words = line.split_whitespace();
        let (Some(name), Some(token)) = (words.next(), words.next()) else {
            return Err(
                "expected `NAME TOKEN [max_sessions=N] [max_worlds=N] [max_cost=N] [admin]`".into(),
            );
        };
        if name == ADMIN_TENANT {
            return Err(format!(
                "the tenant name {ADMIN_TENANT:?} is reserved for --admin-token"
            ));
        }
        let mut tenant = Tenant {
            name: name.into(),
            ..Tenant::default()
        };
        for w in words {
            let number = |v: &str| v.parse::<usize>().map_err(|_| format!("{w}: not a count"));
            match w.split_once('=') {
                Some(("max_sessions", v)) => tenant.max_sessions = Some(number(v)?),
                Some(("max_worlds", v)) => tenant.max_worlds = Some(number(v)?),
                Some(("max_cost", v)) => {
                    tenant.max_cost =
                        Some(v.parse::<u64>().map_err(|_| format!("{w}: not a count"))?)
                }
                None if w == "admin" => tenant.admin = true,
                // A trailing comment would otherwise pass for a bad option.
                _ if w.starts_with('#') => {
                    return Err(format!(
                        "{w}: `#` starts a comment only at the start of a line"
                    ))
                }
                _ => return Err(format!("{w}: unknown option")),
            }
        }
        Ok(Self {
            token: BearerToken::new(token).map_err(|e| format!("{name}: {e}"))?,
            tenant,
        })
    }
}

/// Parses a whole tenants file: one [`TenantToken::parse_line`] a line;
/// blank lines and lines whose first visible character is `#` are skipped.
/// Any bad line, a name or a token given twice, or a token among `others`
/// (`--token`, `--admin-token`) refuses the whole file, naming the line:
/// with a duplicate, which line wins would be a guess.
pub fn parse_tenants_file(text: &str, others: &[&BearerToken]) -> Result<Vec<TenantToken>, String> {
    let mut out: Vec<(usize, TenantToken)> = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let n = i + 1;
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let t = TenantToken::parse_line(line).map_err(|e| format!("line {n}: {e}"))?;
        for (m, seen) in &out {
            if seen.tenant.name == t.tenant.name {
                return Err(format!(
                    "line {n}: tenant {:?} is already named on line {m}",
                    &*t.tenant.name
                ));
            }
            if seen.token == t.token {
                return Err(format!(
                    "line {n}: tenant {:?} has the same token as line {m}",
                    &*t.tenant.name
                ));
            }
        }
        if others.contains(&&t.token) {
            return Err(format!(
                "line {n}: tenant {:?} has the token of --token or --admin-token",
                &*t.tenant.name
            ));
        }
        out.push((n, t));
    }
    Ok(out.into_iter().map(|(_, t)| t).collect())
}

/// The interceptor: when no token is configured everything passes, as the
/// one unnamed tenant.
#[derive(Clone, Debug, Default)]
pub struct Auth {
    tokens: Arc<[(BearerToken, Arc<Tenant>)]>,
    open: Arc<Tenant>,
}

impl Auth {
    /// Accepts `token` (none: everything passes). Refusals are counted
    /// by [`crate::metrics::StatusCountLayer`].
    pub fn new(token: Option<BearerToken>) -> Self {
        let tokens: Vec<TenantToken> = token
            .into_iter()
            .map(|token| TenantToken {
                token,
                tenant: Tenant::default(),
            })
            .collect();
        Self::with_tenants(tokens, Tenant::default())
    }

    /// Accepts each of `tokens` as its tenant; with none, every caller is `open`.
    pub fn with_tenants(tokens: Vec<TenantToken>, open: Tenant) -> Self {
        Self {
            tokens: tokens
                .into_iter()
                .map(|t| (t.token, Arc::new(t.tenant)))
                .collect(),
            open: Arc::new(open),
        }
    }

    /// Checks one request's metadata.
    #[allow(clippy::result_large_err)]
    pub fn check(&self, req: &Request<()>) -> Result<(), Status> {
        self.tenant_of(req).map(|_| ())
    }

    /// The caller's tenant, or UNAUTHENTICATED.
    #[allow(clippy::result_large_err)]
    pub fn tenant_of(&self, req: &Request<()>) -> Result<Arc<Tenant>, Status> {
        if self.tokens.is_empty() {
            return Ok(Arc::clone(&self.open));
        }
        let Some(value) = req.metadata().get("authorization") else {
            return Err(unauthenticated(
                "missing authorization: this server requires `authorization: Bearer <token>` metadata",
            ));
        };
        let value = value.as_bytes();
        // The scheme is case-insensitive (RFC 7235); it is not secret.
        match value.get(..7) {
            Some(scheme) if scheme.eq_ignore_ascii_case(b"bearer ") => {
                self.tenant_of_token(Some(&value[7..]))
            }
            _ => Err(unauthenticated(
                "authorization metadata is not `Bearer <token>`",
            )),
        }
    }

    /// The tenant of a bare token (`None`: none given), or UNAUTHENTICATED;
    /// for callers that carry the token elsewhere than gRPC metadata (the
    /// web viewer's query string).
    #[allow(clippy::result_large_err)]
    pub fn tenant_of_token(&self, given: Option<&[u8]>) -> Result<Arc<Tenant>, Status> {
        if self.tokens.is_empty() {
            return Ok(Arc::clone(&self.open));
        }
        let Some(given) = given else {
            return Err(unauthenticated(
                "missing token: this server requires its bearer token",
            ));
        };
        // Every token is compared, so the time does not tell which matched.
        let mut found = None;
        for (token, tenant) in self.tokens.iter() {
            if constant_time_eq(given, token.expose().as_bytes()) {
                found = Some(tenant);
            }
        }
        match found {
            Some(t) => Ok(Arc::clone(t)),
            None => Err(unauthenticated("invalid bearer token")),
        }
    }
}

impl tonic::service::Interceptor for Auth {
    fn call(&mut self, mut req: Request<()>) -> Result<Request<()>, Status> {
        match self.tenant_of(&req) {
            Ok(tenant) => {
                req.extensions_mut().insert(tenant);
                Ok(req)
            }
            Err(s) => {
                tracing::debug!("refused: {}", s.message());
                Err(s)
            }
        }
    }
}

/// The caller's tenant, as the auth interceptor found it (the unnamed one
/// when the service is called without it, as the fuzzing harness does).
pub(crate) fn tenant_of<T>(request: &Request<T>) -> Arc<Tenant> {
    request
        .extensions()
        .get::<Arc<Tenant>>()
        .cloned()
        .unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tokens_and_comparison() {
        assert!(BearerToken::new("").is_err());
        assert!(BearerToken::new("a b").is_err());
        assert!(BearerToken::new("é").is_err());
        assert_eq!(BearerToken::new(" abc\n").unwrap().expose(), "abc");
        assert_eq!(
            format!("{:?}", BearerToken::new("abc").unwrap()),
            "BearerToken(<redacted>)"
        );
        assert!(constant_time_eq(b"abc", b"abc"));
        assert!(!constant_time_eq(b"abd", b"abc"));
        assert!(!constant_time_eq(b"ab", b"abc"));
        assert!(!constant_time_eq(b"abcd", b"abc"));
        assert!(!constant_time_eq(b"", b"abc"));
    }

    fn file(text: &str) -> Result<Vec<TenantToken>, String> {
        parse_tenants_file(text, &[])
    }

    #[test]
    fn a_hash_inside_a_token_is_part_of_it() {
        let t =
            file("# tenants\n  # indented comment\n\ncarol x#longsecret max_sessions=2\n").unwrap();
        assert_eq!(t.len(), 1);
        assert_eq!(t[0].token.expose(), "x#longsecret");
        assert_eq!(t[0].tenant.max_sessions, Some(2));
        let e = file("carol tok max_sessions=2 # the lab's\n").unwrap_err();
        assert!(e.starts_with("line 1: #:"), "{e}");
        assert!(e.contains("start of a line"), "{e}");
    }

    #[test]
    fn reserved_and_duplicate_entries_refuse_the_file() {
        let e = file("alice a1\n\nadmin tok-x\n").unwrap_err();
        assert!(e.starts_with("line 3:") && e.contains("reserved"), "{e}");
        let e = file("alice a1\nbob b1\nalice a2\n").unwrap_err();
        assert!(e.starts_with("line 3:") && e.contains("line 1"), "{e}");
        let e = file("alice a1\n# c\nbob a1\n").unwrap_err();
        assert!(
            e.starts_with("line 3:") && e.contains("same token as line 1"),
            "{e}"
        );
        assert!(!e.contains("a1"), "the message never shows the token: {e}");
        let admin = BearerToken::new("root-tok").unwrap();
        let e = parse_tenants_file("alice a1\nbob root-tok\n", &[&admin]).unwrap_err();
        assert!(
            e.starts_with("line 2:") && e.contains("--admin-token"),
            "{e}"
        );
        assert_eq!(file("alice a1\nbob b1 admin\n").unwrap().len(), 2);
    }

    #[test]
    fn interceptor_rules() {
        let auth = Auth::new(Some(BearerToken::new("t0k").unwrap()));
        let with = |v: &str| {
            let mut r = Request::new(());
            r.metadata_mut().insert("authorization", v.parse().unwrap());
            r
        };
        assert!(auth.check(&with("Bearer t0k")).is_ok());
        assert!(auth.check(&with("bearer t0k")).is_ok());
        assert!(auth.check(&with("Bearer t0k2")).is_err());
        assert!(auth.check(&with("Basic t0k")).is_err());
        assert!(auth.check(&with("t0k")).is_err());
        let e = auth.check(&Request::new(())).unwrap_err();
        assert_eq!(e.code(), tonic::Code::Unauthenticated);
        assert!(Auth::default().check(&Request::new(())).is_ok());
    }
}
