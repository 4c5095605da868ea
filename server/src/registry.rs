//! The live sessions, the caps on them and idle-session reaping.

use std::collections::BTreeMap;
use std::ops::Bound;
use std::sync::{Arc, RwLock};
use std::time::Duration;

use uavsim::Batch;

use crate::auth::Tenant;
use crate::edge::{CreateLimits, NewSession};
use crate::error::{Error, Reason, Result};
use crate::metrics::{Load, Metrics};
use crate::session::{Ownership, Session, SessionOptions, TickHook};

/// Caps and behaviour of the registry.
#[derive(Clone, Copy, Debug)]
pub struct RegistryLimits {
    /// Live sessions at most.
    pub max_sessions: usize,
    /// Worlds per session at most.
    pub max_worlds_per_session: usize,
    /// Worlds over all live sessions at most (bounds the memory the
    /// sessions take; each world is a few hundred bytes plus its share of
    /// the reply buffer each role keeps for the session's life).
    pub max_total_worlds: usize,
    /// Largest message the server sends or receives.
    pub max_message_bytes: usize,
    /// Work units one step of a session may cost at most.
    pub max_tick_cost: u64,
    /// Options every session gets.
    pub session: SessionOptions,
}

/// The live sessions by id.
pub struct Registry {
    limits: RegistryLimits,
    // Ordered, so that ListSessions pages by id.
    sessions: RwLock<BTreeMap<String, Arc<Session>>>,
    metrics: Option<Arc<Metrics>>,
    tick_hook: RwLock<Option<TickHook>>,
    /// Set by [`Registry::close_all`]: from then on every request gets UNAVAILABLE.
    shutting_down: std::sync::atomic::AtomicBool,
}

impl std::fmt::Debug for Registry {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Registry")
            .field("limits", &self.limits)
            .field("sessions", &self.len())
            .finish_non_exhaustive()
    }
}

impl Registry {
    /// An empty registry with `limits` that counts into `metrics`.
    pub fn with_metrics(limits: RegistryLimits, metrics: Option<Arc<Metrics>>) -> Self {
        Self {
            limits,
            sessions: RwLock::new(BTreeMap::new()),
            metrics,
            tick_hook: RwLock::new(None),
            shutting_down: std::sync::atomic::AtomicBool::new(false),
        }
    }

    /// Sessions created from now on call `hook` with their label before
    /// each tick's simulation work (in-process tests make a session panic or
    /// stall with it; nothing on the network can set it).
    #[doc(hidden)]
    pub fn set_tick_hook(&self, hook: Option<TickHook>) {
        *self.tick_hook.write().unwrap_or_else(|e| e.into_inner()) = hook;
    }

    /// Worlds over all live sessions.
    pub fn total_worlds(&self) -> usize {
        self.sessions
            .read()
            .unwrap_or_else(|e| e.into_inner())
            .values()
            .map(|s| s.num_worlds())
            .sum()
    }

    /// The registry's limits.
    pub fn limits(&self) -> &RegistryLimits {
        &self.limits
    }

    /// Number of live sessions.
    pub fn len(&self) -> usize {
        self.sessions
            .read()
            .unwrap_or_else(|e| e.into_inner())
            .len()
    }

    /// True when no session is live.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The caps a CreateSession is checked against at the edge.
    pub fn create_limits(&self) -> CreateLimits {
        CreateLimits {
            max_worlds_per_session: self.limits.max_worlds_per_session,
            max_message_bytes: self.limits.max_message_bytes,
            max_tick_cost: self.limits.max_tick_cost,
        }
    }

    /// Builds the batch of `new` (checked at the edge) and registers the new
    /// session as `tenant`'s, within the server's caps and the tenant's quota.
    pub fn create(&self, new: NewSession, tenant: &Tenant) -> Result<Arc<Session>> {
        // Asked again although the service asked first: shutdown may have begun since.
        self.check_serving()?;
        let n = new.options.num_worlds;
        let cost = new.step_cost().units();
        if self.len() >= self.limits.max_sessions {
            return Err(self.too_many());
        }
        if self.total_worlds() + n > self.limits.max_total_worlds {
            return Err(self.too_many_worlds(n));
        }
        self.check_quota(
            &self.sessions.read().unwrap_or_else(|e| e.into_inner()),
            tenant,
            n,
            cost,
        )?;
        let batch = Batch::new(new.config, new.options)?;
        let hook = self
            .tick_hook
            .read()
            .unwrap_or_else(|e| e.into_inner())
            .clone();
        let session = Arc::new(Session::owned(
            batch,
            new.label,
            self.limits.session,
            self.metrics.clone(),
            Ownership::new(Arc::clone(&tenant.name)),
            hook,
        ));
        let mut map = self.sessions.write().unwrap_or_else(|e| e.into_inner());
        if map.len() >= self.limits.max_sessions {
            return Err(self.too_many());
        }
        let live: usize = map.values().map(|s| s.num_worlds()).sum();
        if live + n > self.limits.max_total_worlds {
            return Err(self.too_many_worlds(n));
        }
        // Checked again under the write lock: two creates may race.
        self.check_quota(&map, tenant, n, cost)?;
        map.insert(session.id().to_string(), Arc::clone(&session));
        if let Some(m) = &self.metrics {
            m.sessions_created.inc();
        }
        Ok(session)
    }

    /// Refuses `n` more worlds of a step cost of `cost` units, or one more
    /// session, over `tenant`'s quota.
    fn check_quota(
        &self,
        map: &BTreeMap<String, Arc<Session>>,
        tenant: &Tenant,
        n: usize,
        cost: u64,
    ) -> Result<()> {
        if tenant.max_sessions.is_none() && tenant.max_worlds.is_none() && tenant.max_cost.is_none()
        {
            return Ok(());
        }
        let own = map
            .values()
            .filter(|s| *s.ownership().tenant == *tenant.name);
        let (sessions, worlds, spent) = own.fold((0, 0, 0u64), |(c, w, u), s| {
            (
                c + 1,
                w + s.num_worlds(),
                u.saturating_add(s.step_cost().units()),
            )
        });
        if let Some(m) = tenant.max_cost.filter(|&m| spent.saturating_add(cost) > m) {
            return Err(Error::refused(Reason::TenantQuota, format!(
                "a session whose step costs {cost} work units would exceed tenant {:?}'s quota of {m} work units per step over its sessions ({spent} in use)",
                &*tenant.name
            )));
        }
        if tenant.max_sessions.is_some_and(|m| sessions >= m) {
            return Err(Error::refused(
                Reason::TenantQuota,
                format!(
                    "tenant {:?} already holds its quota of {} sessions",
                    &*tenant.name,
                    tenant.max_sessions.unwrap_or(0)
                ),
            ));
        }
        if tenant.max_worlds.is_some_and(|m| worlds + n > m) {
            return Err(Error::refused(Reason::TenantQuota, format!(
                "num_worlds: {n} more worlds would exceed tenant {:?}'s quota of {} worlds ({worlds} in use)",
                &*tenant.name,
                tenant.max_worlds.unwrap_or(0)
            )));
        }
        Ok(())
    }

    fn too_many_worlds(&self, n: usize) -> Error {
        Error::refused(Reason::ServerLimit, format!(
            "num_worlds: {n} more worlds would exceed the server's max_total_worlds of {} over all sessions",
            self.limits.max_total_worlds
        ))
    }

    fn too_many(&self) -> Error {
        Error::refused(
            Reason::ServerLimit,
            format!(
                "the server already hosts its maximum of {} sessions",
                self.limits.max_sessions
            ),
        )
    }

    /// Refuses every request once the server is shutting down (the service
    /// asks first, so that shutdown wins over a request's own faults).
    pub fn check_serving(&self) -> Result<()> {
        if self
            .shutting_down
            .load(std::sync::atomic::Ordering::Acquire)
        {
            return Err(Error::refused(
                Reason::ShuttingDown,
                "the server is shutting down; its sessions are closed",
            ));
        }
        Ok(())
    }

    /// The session `id`.
    pub fn get(&self, id: &str) -> Result<Arc<Session>> {
        self.check_serving()?;
        if id.is_empty() {
            return Err(Error::invalid("session_id", "is required"));
        }
        self.sessions
            .read()
            .unwrap_or_else(|e| e.into_inner())
            .get(id)
            .cloned()
            .ok_or_else(|| Error::no_session(id))
    }

    /// The session `id` and its agent `agent_id`, if `tenant` joined that
    /// agent: the check of every agent-scoped RPC. A session the tenant
    /// cannot reach (not its own, no agent of its in it) is NOT_FOUND in
    /// the words an unknown id gets; another tenant's agent in a session it
    /// can reach is NOT_FOUND as an unknown agent.
    pub fn get_agent(&self, id: &str, agent_id: &str, tenant: &Tenant) -> Result<Arc<Session>> {
        let session = self.get(id)?;
        // An agent of this tenant's proves the session reachable: one lock
        // on the hot path. Only a refusal asks which NOT_FOUND to give.
        match session.check_agent_of(agent_id, tenant) {
            Ok(()) => Ok(session),
            Err(_) if !session.admits(tenant) => Err(Error::no_session(id)),
            // Closing took its agents: say why, as the session would.
            Err(_) if session.is_closed() => Err(Error::refused(
                Reason::SessionClosed,
                format!("session {id} is closed"),
            )),
            Err(e) => Err(e),
        }
    }

    /// The session `id` for a JoinSession of `tenant` holding `credential`:
    /// one it may reach, or any whose credential it holds (a partner handed
    /// the join secret); otherwise NOT_FOUND as an unknown id.
    pub fn get_joinable(
        &self,
        id: &str,
        tenant: &Tenant,
        credential: &str,
    ) -> Result<Arc<Session>> {
        let session = self.get(id)?;
        if session.admits(tenant) || session.takes_credential(credential) {
            Ok(session)
        } else {
            Err(Error::no_session(id))
        }
    }

    /// Every live session, in id order.
    pub fn list(&self) -> Vec<Arc<Session>> {
        self.sessions
            .read()
            .unwrap_or_else(|e| e.into_inner())
            .values()
            .cloned()
            .collect()
    }

    /// One page of at most `size` sessions that `tenant` may see (all for
    /// an admin), in id order after `page_token`, and the token of the next
    /// page (empty on the last).
    pub fn list_page(
        &self,
        tenant: &Tenant,
        size: usize,
        page_token: &str,
    ) -> (Vec<Arc<Session>>, String) {
        let start = if page_token.is_empty() {
            Bound::Unbounded
        } else {
            Bound::Excluded(page_token)
        };
        let map = self.sessions.read().unwrap_or_else(|e| e.into_inner());
        let mut visible = map
            .range::<str, _>((start, Bound::Unbounded))
            .map(|(_, s)| s)
            .filter(|s| !s.is_closed())
            .filter(|s| tenant.admin || *s.ownership().tenant == *tenant.name);
        let page: Vec<Arc<Session>> = visible.by_ref().take(size).cloned().collect();
        let next = match (visible.next(), page.last()) {
            (Some(_), Some(last)) => last.id().to_string(),
            _ => String::new(),
        };
        (page, next)
    }

    /// Removes and closes session `id` for a caller holding `owner_token`
    /// (any caller with an admin token).
    pub fn close_owned(
        &self,
        id: &str,
        owner_token: &str,
        tenant: &Tenant,
        why: &str,
    ) -> Result<()> {
        let session = self.get(id)?;
        if !tenant.admin {
            session.check_owner(owner_token)?;
        }
        self.close(id, why)
    }

    /// Removes and closes session `id`.
    pub fn close(&self, id: &str, why: &str) -> Result<()> {
        if id.is_empty() {
            return Err(Error::invalid("session_id", "is required"));
        }
        let session = self
            .sessions
            .write()
            .unwrap_or_else(|e| e.into_inner())
            .remove(id)
            .ok_or_else(|| Error::no_session(id))?;
        // Outside the registry's lock: closing takes the session's.
        session.close(why);
        Ok(())
    }

    /// Closes every session (at shutdown).
    pub fn close_all(&self, why: &str) {
        self.shutting_down
            .store(true, std::sync::atomic::Ordering::Release);
        let all: Vec<Arc<Session>> =
            std::mem::take(&mut *self.sessions.write().unwrap_or_else(|e| e.into_inner()))
                .into_values()
                .collect();
        for s in all {
            s.close(why);
        }
    }

    /// Closes the sessions idle for longer than `ttl` (not those in a tick);
    /// returns their ids. Also drops sessions already closed but still
    /// listed (a tick that panicked closes its session in place), without
    /// counting them as reaped.
    ///
    /// Never waits for a session: the candidates are copied out of the map
    /// (idle times are read without locks), each is closed only if its lock
    /// is free ([`Session::close_if_idle`] decides and closes under it), and
    /// the closed ones leave the map afterwards. A busy session is simply
    /// not idle.
    pub fn reap_idle(&self, ttl: Duration) -> Vec<String> {
        let candidates: Vec<Arc<Session>> = self
            .sessions
            .read()
            .unwrap_or_else(|e| e.into_inner())
            .values()
            .filter(|s| s.is_closed() || s.idle_for() > ttl)
            .cloned()
            .collect();
        let mut reaped = Vec::new();
        let mut gone = Vec::new();
        for s in candidates {
            if s.close_if_idle(ttl, "was closed by the server after being idle") {
                reaped.push(s.id().to_string());
                gone.push(s);
            } else if s.is_closed() {
                gone.push(s);
            }
        }
        if !gone.is_empty() {
            let mut map = self.sessions.write().unwrap_or_else(|e| e.into_inner());
            for s in &gone {
                if map.get(s.id()).is_some_and(|m| Arc::ptr_eq(m, s)) {
                    map.remove(s.id());
                }
            }
        }
        if let Some(m) = &self.metrics {
            m.sessions_reaped.inc_by(reaped.len() as u64);
        }
        reaped
    }
}

impl Load for Registry {
    fn sessions(&self) -> usize {
        self.len()
    }
    fn worlds(&self) -> usize {
        self.total_worlds()
    }
}
