//! Who may do what with a session: the tenant that created it, the owner's
//! token and the partner's join secret.

use std::sync::Arc;

use crate::auth::constant_time_eq;
use crate::ids::new_secret;

/// A session's creator and credentials.
#[derive(Clone, Debug)]
pub struct Ownership {
    /// The creating tenant's name (the bearer token's).
    pub tenant: Arc<str>,
    owner_token: String,
    join_secret: String,
}

impl Ownership {
    /// Fresh credentials for a session of `tenant`.
    pub fn new(tenant: Arc<str>) -> Self {
        Self {
            tenant,
            owner_token: new_secret("o"),
            join_secret: new_secret("j"),
        }
    }
    /// The owner's credential (CloseSession, JoinSession).
    pub fn owner_token(&self) -> &str {
        &self.owner_token
    }
    /// The partner's credential (JoinSession only).
    pub fn join_secret(&self) -> &str {
        &self.join_secret
    }
    /// Whether `token` is the owner's (compared in constant time).
    pub(super) fn is_owner(&self, token: &str) -> bool {
        constant_time_eq(token.as_bytes(), self.owner_token.as_bytes())
    }
    /// Whether `credential` may join: the owner token or the join secret.
    pub(super) fn may_join(&self, credential: &str) -> bool {
        // Both compared, so the time taken does not tell which one matched.
        let owner = self.is_owner(credential);
        let partner = constant_time_eq(credential.as_bytes(), self.join_secret.as_bytes());
        owner | partner
    }
}
