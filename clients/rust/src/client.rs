//! Connecting: [`ClientOptions`], the bearer-token interceptor and [`Client`].

use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use tonic::metadata::{Ascii, MetadataValue};
use tonic::service::interceptor::InterceptedService;
use tonic::transport::{Channel, Endpoint};

use uavsim_proto::v1 as pb;
use uavsim_proto::v1::simulator_client::SimulatorClient;

use crate::error::{Error, Result};
use crate::session::{Agent, Session};
use crate::types::{Role, ServerInfo, SessionConfig, SessionInfo};

/// The tonic client type the crate wraps (a channel with the auth
/// interceptor), for callers who need a raw RPC the typed API lacks.
pub type RawClient = SimulatorClient<InterceptedService<Channel, AuthInterceptor>>;

/// TLS settings for [`ClientOptions::tls`].
///
/// TLS needs the crate's `tls` feature (tonic's `tls-ring`: rustls with the
/// ring provider); without it, connecting with TLS options set fails with
/// [`Error::InvalidArgument`]. The address must then use `https://`.
#[derive(Clone, Debug, Default)]
pub struct TlsOptions {
    /// PEM of the CA certificate(s) that sign the server's certificate.
    /// Without it, no roots are trusted (this crate enables no system or
    /// webpki roots, to keep its build small).
    pub ca_certificate_pem: Option<Vec<u8>>,
    /// The name to verify the server's certificate against (default: the
    /// address's host).
    pub domain_name: Option<String>,
    /// A client certificate and key, both PEM, for mutual TLS.
    pub client_identity_pem: Option<(Vec<u8>, Vec<u8>)>,
}

/// How to connect. `ClientOptions::default()` is a plain-text connection
/// without a token.
///
/// ```
/// use std::time::Duration;
/// use uavsim_client::ClientOptions;
/// let opts = ClientOptions::default()
///     .bearer_token("s3cret")
///     .connect_timeout(Duration::from_secs(2));
/// assert_eq!(opts.bearer_token.as_deref(), Some("s3cret"));
/// ```
#[derive(Clone, Debug)]
pub struct ClientOptions {
    /// A token sent as `authorization: Bearer <token>` metadata on every
    /// call.
    pub bearer_token: Option<String>,
    /// TLS settings; `None` is plain text (`http://`).
    pub tls: Option<TlsOptions>,
    /// How long connecting may take (default 10 s).
    pub connect_timeout: Option<Duration>,
    /// A timeout for every unary call (default none: a two-agent step may
    /// wait up to the server's barrier deadline). Step streams are not cut.
    pub request_timeout: Option<Duration>,
    /// Largest response accepted, bytes (default 256 MiB; tonic's own
    /// default of 4 MiB is too small for large N).
    pub max_decoding_message_size: usize,
    /// Largest request sent, bytes (default 256 MiB).
    pub max_encoding_message_size: usize,
    /// Queue depth of a step stream's outgoing requests (default 64).
    pub stream_buffer: usize,
}

impl Default for ClientOptions {
    fn default() -> Self {
        Self {
            bearer_token: None,
            tls: None,
            connect_timeout: Some(Duration::from_secs(10)),
            request_timeout: None,
            max_decoding_message_size: 256 << 20,
            max_encoding_message_size: 256 << 20,
            stream_buffer: 64,
        }
    }
}

impl ClientOptions {
    /// Sets the bearer token.
    pub fn bearer_token(mut self, token: impl Into<String>) -> Self {
        self.bearer_token = Some(token.into());
        self
    }
    /// Sets TLS options (needs the `tls` feature).
    pub fn tls(mut self, tls: TlsOptions) -> Self {
        self.tls = Some(tls);
        self
    }
    /// Sets the connect timeout.
    pub fn connect_timeout(mut self, timeout: Duration) -> Self {
        self.connect_timeout = Some(timeout);
        self
    }
    /// Sets a timeout for unary calls.
    pub fn request_timeout(mut self, timeout: Duration) -> Self {
        self.request_timeout = Some(timeout);
        self
    }
}

/// Adds `authorization: Bearer <token>` to every request when a token is
/// set; passes requests through untouched otherwise.
#[derive(Clone, Debug, Default)]
pub struct AuthInterceptor {
    header: Option<MetadataValue<Ascii>>,
}

impl AuthInterceptor {
    /// An interceptor for `token` (`None`: no header). Fails when the token
    /// is not valid header text.
    pub fn new(token: Option<&str>) -> Result<Self> {
        let header = token
            .map(|t| {
                format!("Bearer {t}")
                    .parse::<MetadataValue<Ascii>>()
                    .map_err(|_| {
                        Error::InvalidArgument("bearer token is not valid header text".into())
                    })
            })
            .transpose()?;
        Ok(Self { header })
    }
}

impl tonic::service::Interceptor for AuthInterceptor {
    fn call(
        &mut self,
        mut req: tonic::Request<()>,
    ) -> std::result::Result<tonic::Request<()>, tonic::Status> {
        if let Some(h) = &self.header {
            req.metadata_mut().insert("authorization", h.clone());
        }
        Ok(req)
    }
}

/// Splits a join ticket `"<session_id>:<join_secret>"` into the session id
/// and the join secret; a bare session id (no `:`) gives `(id, None)`.
/// Session ids never contain `:`.
///
/// ```
/// use uavsim_client::parse_join_ticket;
/// assert_eq!(parse_join_ticket("s1-00ff:abc").unwrap(), ("s1-00ff", Some("abc")));
/// assert_eq!(parse_join_ticket("s1-00ff").unwrap(), ("s1-00ff", None));
/// assert!(parse_join_ticket("s1-00ff:").is_err());
/// assert!(parse_join_ticket(":abc").is_err());
/// ```
pub fn parse_join_ticket(ticket: &str) -> Result<(&str, Option<&str>)> {
    let ticket = ticket.trim();
    let (id, secret) = match ticket.split_once(':') {
        Some((id, secret)) => (id, Some(secret)),
        None => (ticket, None),
    };
    if id.is_empty() {
        return Err(Error::InvalidArgument(format!(
            "not a session id or join ticket: {ticket:?}"
        )));
    }
    if secret.is_some_and(str::is_empty) {
        return Err(Error::InvalidArgument(format!(
            "join ticket for session {id:?} has an empty join secret"
        )));
    }
    Ok((id, secret))
}

/// `"<session_id>:<join_secret>"`.
pub(crate) fn make_ticket(session_id: &str, join_secret: &str) -> String {
    format!("{session_id}:{join_secret}")
}

/// The credentials a [`Client`] knows for one session.
#[derive(Clone, Default)]
pub(crate) struct Credentials {
    pub(crate) owner_token: Option<Arc<str>>,
    pub(crate) join_secret: Option<Arc<str>>,
}

/// Session id -> credentials, shared by a client's clones. Its `Debug`
/// shows how many sessions it holds, never a secret.
#[derive(Clone, Default)]
struct CredentialStore(Arc<Mutex<HashMap<String, Credentials>>>);

impl std::fmt::Debug for CredentialStore {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let n = self.0.lock().map(|m| m.len()).unwrap_or(0);
        write!(f, "CredentialStore({n} sessions)")
    }
}

impl CredentialStore {
    fn get(&self, id: &str) -> Credentials {
        self.0
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .get(id)
            .cloned()
            .unwrap_or_default()
    }
    fn update(&self, id: &str, f: impl FnOnce(&mut Credentials)) {
        let mut map = self.0.lock().unwrap_or_else(|e| e.into_inner());
        f(map.entry(id.to_string()).or_default());
    }
    fn forget(&self, id: &str) {
        self.0.lock().unwrap_or_else(|e| e.into_inner()).remove(id);
    }
}

/// One page of `ListSessions` ([`Client::list_sessions_page`]).
#[derive(Clone, Debug, PartialEq)]
pub struct SessionPage {
    /// The sessions of this page, in session-id order.
    pub sessions: Vec<SessionInfo>,
    /// The `page_token` of the next page; empty on the last page.
    pub next_page_token: String,
}

/// A connection to a uavsim server. Cheap to clone: clones share one HTTP/2
/// connection, and every handle ([`Session`], [`Agent`](crate::Agent)) holds
/// one.
///
/// Session credentials: [`Client::create_session`] returns the session's
/// owner token (which [`Client::close_session`] needs) and join secret, and
/// the client (with its clones) remembers both, so joining and closing by
/// bare session id keep working for the sessions it created. Another process
/// joins with the session's join ticket ([`Session::join_ticket`],
/// `"<session_id>:<join_secret>"`): [`Client::open_session`] or
/// [`Client::join`] take it. Without the right credential the server answers
/// PERMISSION_DENIED; a join ticket cannot close the session.
///
/// ```no_run
/// # async fn demo() -> uavsim_client::Result<()> {
/// use uavsim_client::{Client, Role, Scenario, SessionConfig};
/// let client = Client::connect("127.0.0.1:50051").await?;
/// let session = client.create_session(SessionConfig::new(Scenario::FlyToPoint).num_worlds(8)).await?;
/// let agent = session.join(Role::Evader).await?;
/// let first = agent.reset(None, None).await?;
/// let out = agent.step(&vec![0.6; 8 * 2]).await?;
/// println!("{} -> {:?}", first.observations.len(), out.rewards);
/// session.close().await?;
/// # Ok(()) }
/// ```
#[derive(Clone, Debug)]
pub struct Client {
    raw: RawClient,
    options: ClientOptions,
    credentials: CredentialStore,
}

/// Turns `host:port` into `http://host:port` (or `https://` with TLS);
/// leaves an address with a scheme alone.
pub(crate) fn normalize_addr(addr: &str, tls: bool) -> String {
    if addr.contains("://") {
        addr.to_string()
    } else if tls {
        format!("https://{addr}")
    } else {
        format!("http://{addr}")
    }
}

impl Client {
    /// Connects in plain text to `addr` (`host:port` or `http://host:port`).
    pub async fn connect(addr: impl AsRef<str>) -> Result<Self> {
        Self::connect_with(addr, ClientOptions::default()).await
    }

    /// Connects to `addr` with `options`.
    pub async fn connect_with(addr: impl AsRef<str>, options: ClientOptions) -> Result<Self> {
        let uri = normalize_addr(addr.as_ref(), options.tls.is_some());
        let mut endpoint = Endpoint::from_shared(uri.clone())
            .map_err(|e| Error::InvalidArgument(format!("address {uri:?}: {e}")))?
            .tcp_nodelay(true);
        if let Some(t) = options.connect_timeout {
            endpoint = endpoint.connect_timeout(t);
        }
        if let Some(t) = options.request_timeout {
            endpoint = endpoint.timeout(t);
        }
        if let Some(tls) = &options.tls {
            endpoint = apply_tls(endpoint, tls)?;
        }
        let channel = endpoint.connect().await?;
        Self::from_channel(channel, options)
    }

    /// Wraps an existing channel (e.g. one made with a custom connector).
    /// The channel's own TLS and timeouts apply; `options` supplies the
    /// token, message-size caps and stream buffer.
    pub fn from_channel(channel: Channel, options: ClientOptions) -> Result<Self> {
        let interceptor = AuthInterceptor::new(options.bearer_token.as_deref())?;
        let raw = SimulatorClient::with_interceptor(channel, interceptor)
            .max_decoding_message_size(options.max_decoding_message_size)
            .max_encoding_message_size(options.max_encoding_message_size);
        Ok(Self {
            raw,
            options,
            credentials: CredentialStore::default(),
        })
    }

    /// The underlying tonic client.
    pub fn raw(&self) -> RawClient {
        self.raw.clone()
    }

    /// The options this client was made with.
    pub fn options(&self) -> &ClientOptions {
        &self.options
    }

    /// Protocol version, capabilities and limits of the server.
    pub async fn server_info(&self) -> Result<ServerInfo> {
        let r = self
            .raw()
            .get_server_info(pb::GetServerInfoRequest {})
            .await?;
        r.into_inner().try_into()
    }

    /// Creates a session. Every world awaits its first reset: join, then
    /// reset, then step. The session's owner token and join secret are kept
    /// in the returned [`Session`] and in this client.
    pub async fn create_session(&self, config: SessionConfig) -> Result<Session> {
        let r = self
            .raw()
            .create_session(config.to_request())
            .await?
            .into_inner();
        let spec = crate::types::spec_required(r.spec, "create session")?;
        let creds = Credentials {
            owner_token: (!r.owner_token.is_empty()).then(|| r.owner_token.into()),
            join_secret: (!r.join_secret.is_empty()).then(|| r.join_secret.into()),
        };
        self.credentials
            .update(&r.session_id, |c| *c = creds.clone());
        Ok(Session::new(self.clone(), r.session_id, spec, creds))
    }

    /// A handle on an existing session, fetching its spec: `session` is a
    /// join ticket `"<session_id>:<join_secret>"` (what another process's
    /// [`Session::join_ticket`] gave), or the bare id of a session this
    /// client created (or opened with a ticket before). NOT_FOUND when there
    /// is no such session; joining it without the right credential is
    /// PERMISSION_DENIED.
    pub async fn open_session(&self, session: impl AsRef<str>) -> Result<Session> {
        let (id, secret) = parse_join_ticket(session.as_ref())?;
        let info = self.get_session(id).await?;
        let mut creds = self.credentials.get(id);
        if let Some(secret) = secret {
            creds.join_secret = Some(secret.into());
        }
        Ok(Session::new(self.clone(), id.to_string(), info.spec, creds))
    }

    /// Takes `role` of a session by join ticket (or by the bare id of a
    /// session this client created): [`Client::open_session`], then
    /// [`Session::join`].
    pub async fn join(&self, session: impl AsRef<str>, role: Role) -> Result<Agent> {
        self.open_session(session).await?.join(role).await
    }

    /// Describes one session (takes a session id or a join ticket).
    pub async fn get_session(&self, session_id: &str) -> Result<SessionInfo> {
        let (id, _) = parse_join_ticket(session_id)?;
        let r = self
            .raw()
            .get_session(pb::GetSessionRequest {
                session_id: id.to_string(),
            })
            .await?;
        r.into_inner().try_into()
    }

    /// The owner token of a session this client created.
    pub fn owner_token(&self, session_id: &str) -> Option<String> {
        let (id, _) = parse_join_ticket(session_id).ok()?;
        self.credentials.get(id).owner_token.map(|t| t.to_string())
    }

    /// The join ticket of a session this client created or joined with a
    /// ticket.
    pub fn join_ticket(&self, session_id: &str) -> Option<String> {
        let (id, secret) = parse_join_ticket(session_id).ok()?;
        let secret = match secret {
            Some(s) => s.to_string(),
            None => self.credentials.get(id).join_secret?.to_string(),
        };
        Some(make_ticket(id, &secret))
    }

    /// Remembers a join secret that worked for `session_id`.
    pub(crate) fn remember_join_secret(&self, session_id: &str, secret: &Arc<str>) {
        self.credentials
            .update(session_id, |c| c.join_secret = Some(secret.clone()));
    }

    /// The credentials this client knows for `session_id`.
    pub(crate) fn credentials_of(&self, session_id: &str) -> Credentials {
        self.credentials.get(session_id)
    }

    /// Lists the caller's live sessions (those of its bearer token's tenant;
    /// every session for an admin token), following the pages to the last.
    pub async fn list_sessions(&self) -> Result<Vec<SessionInfo>> {
        self.list_sessions_with_page_size(0).await
    }

    /// Like [`Client::list_sessions`], asking for `page_size` sessions per
    /// page (1 to 1000; 0 for the server's default, 100).
    pub async fn list_sessions_with_page_size(&self, page_size: u32) -> Result<Vec<SessionInfo>> {
        let mut all = Vec::new();
        let mut token = String::new();
        let mut seen = std::collections::HashSet::new();
        loop {
            let page = self.list_sessions_page(page_size, &token).await?;
            all.extend(page.sessions);
            if page.next_page_token.is_empty() {
                return Ok(all);
            }
            if !seen.insert(page.next_page_token.clone()) {
                return Err(Error::protocol(format!(
                    "list sessions: the server repeated page token {:?}",
                    page.next_page_token
                )));
            }
            token = page.next_page_token;
        }
    }

    /// One page of `ListSessions`: `page_size` sessions at most (0 for the
    /// server's default, 100; more than 1000 is INVALID_ARGUMENT), starting
    /// after the page whose `next_page_token` is `page_token` (empty for the
    /// first page).
    pub async fn list_sessions_page(
        &self,
        page_size: u32,
        page_token: &str,
    ) -> Result<SessionPage> {
        let r = self
            .raw()
            .list_sessions(pb::ListSessionsRequest {
                page_size,
                page_token: page_token.to_string(),
            })
            .await?
            .into_inner();
        Ok(SessionPage {
            sessions: r
                .sessions
                .into_iter()
                .map(TryInto::try_into)
                .collect::<Result<_>>()?,
            next_page_token: r.next_page_token,
        })
    }

    /// Closes a session by id, with the owner token this client got when it
    /// created the session (none otherwise: then only an admin token may
    /// close it). Agents waiting in a tick get ABORTED. PERMISSION_DENIED
    /// without the right owner token; a join ticket is read as its session
    /// id (its secret cannot close the session).
    pub async fn close_session(&self, session_id: &str) -> Result<()> {
        let (id, _) = parse_join_ticket(session_id)?;
        let token = self.credentials.get(id).owner_token;
        self.close_session_inner(id, token.as_deref().unwrap_or(""))
            .await
    }

    /// Closes a session with the owner token given (e.g. one handed over
    /// from the process that created it).
    pub async fn close_session_with_token(
        &self,
        session_id: &str,
        owner_token: &str,
    ) -> Result<()> {
        let (id, _) = parse_join_ticket(session_id)?;
        self.close_session_inner(id, owner_token).await
    }

    async fn close_session_inner(&self, id: &str, owner_token: &str) -> Result<()> {
        self.raw()
            .close_session(pb::CloseSessionRequest {
                session_id: id.to_string(),
                owner_token: owner_token.to_string(),
            })
            .await?;
        self.credentials.forget(id);
        Ok(())
    }
}

#[cfg(feature = "tls")]
fn apply_tls(endpoint: Endpoint, tls: &TlsOptions) -> Result<Endpoint> {
    use tonic::transport::{Certificate, ClientTlsConfig, Identity};
    let mut cfg = ClientTlsConfig::new();
    if let Some(ca) = &tls.ca_certificate_pem {
        cfg = cfg.ca_certificate(Certificate::from_pem(ca));
    }
    if let Some(d) = &tls.domain_name {
        cfg = cfg.domain_name(d.clone());
    }
    if let Some((cert, key)) = &tls.client_identity_pem {
        cfg = cfg.identity(Identity::from_pem(cert, key));
    }
    Ok(endpoint.tls_config(cfg)?)
}

#[cfg(not(feature = "tls"))]
fn apply_tls(_endpoint: Endpoint, _tls: &TlsOptions) -> Result<Endpoint> {
    Err(Error::InvalidArgument(
        "TLS requested but uavsim-client was built without its `tls` feature".into(),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use tonic::service::Interceptor;

    #[test]
    fn interceptor_adds_bearer() {
        let mut i = AuthInterceptor::new(Some("abc")).unwrap();
        let req = i.call(tonic::Request::new(())).unwrap();
        assert_eq!(req.metadata().get("authorization").unwrap(), "Bearer abc");
        let mut none = AuthInterceptor::new(None).unwrap();
        assert!(none
            .call(tonic::Request::new(()))
            .unwrap()
            .metadata()
            .get("authorization")
            .is_none());
        assert_eq!(
            AuthInterceptor::new(Some("bad\ntoken")).unwrap_err().code(),
            tonic::Code::InvalidArgument
        );
    }

    #[test]
    fn addresses() {
        assert_eq!(normalize_addr("127.0.0.1:1", false), "http://127.0.0.1:1");
        assert_eq!(normalize_addr("h:1", true), "https://h:1");
        assert_eq!(normalize_addr("http://h:1", true), "http://h:1");
    }
}
