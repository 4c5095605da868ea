//! Which tenant may reach a session and its agents, and the agents'
//! shared regions, which follow the same rule.
//!
//! A session is reachable by the tenant that created it and by any tenant
//! holding one of its agents (a partner joins with the join secret). An
//! agent answers only the tenant that joined it. Everything else gets the
//! NOT_FOUND an unknown id gets, in the same words.

use uavsim_proto::v1 as pb;

use super::Session;
use crate::auth::Tenant;
use crate::error::{Error, Reason, Result};
use crate::ids::show;
use crate::shared::{self, Lease};

impl Session {
    /// Whether `tenant` may reach this session: it created it or holds one
    /// of its agents.
    pub fn admits(&self, tenant: &Tenant) -> bool {
        if *self.ownership.tenant == *tenant.name {
            return true;
        }
        let st = self.lock();
        st.agents
            .iter()
            .flatten()
            .any(|a| *a.tenant == *tenant.name)
    }

    /// Whether `credential` may join this session (the owner token or the
    /// join secret, compared in constant time).
    pub fn takes_credential(&self, credential: &str) -> bool {
        self.ownership.may_join(credential)
    }

    /// Ok when `agent_id` holds a role of this session and was joined by
    /// `tenant`; NOT_FOUND otherwise, the same as for an unknown agent.
    pub fn check_agent_of(&self, agent_id: &str, tenant: &Tenant) -> Result<()> {
        let st = self.lock();
        let role = self.role_of(&st, agent_id)?;
        match &st.agents[role.index()] {
            Some(a) if *a.tenant == *tenant.name => Ok(()),
            _ => Err(self.no_agent(agent_id)),
        }
    }

    /// A fresh shared region for `agent_id` (checked under the session's
    /// lock, so that an agent leaving meanwhile cannot leave one behind);
    /// `lease` is its place in its tenant's quota.
    pub fn share_results(
        &self,
        agent_id: &str,
        token: u64,
        lease: impl FnOnce() -> Result<Lease>,
    ) -> Result<pb::ShareStepResultsResponse> {
        let st = self.lock();
        self.check_open(&st)?;
        self.role_of(&st, agent_id)?;
        let caps = shared::capacities(self.num_worlds, self.observation_size());
        self.shared.share(agent_id, caps, token, lease)
    }

    /// NOT_FOUND for `agent_id` (another tenant's agent gets the same words).
    pub(super) fn no_agent(&self, agent_id: &str) -> Error {
        Error::refused(
            Reason::AgentNotFound,
            // A client that opens a connection per call (grpcurl) meets
            // this after JoinSession: say why.
            format!(
                "agent {} has not joined session {}, or has left it: an agent \
                 belongs to the connection it joined on, and leaves when that \
                 connection closes",
                show(agent_id),
                self.id
            ),
        )
    }
}
