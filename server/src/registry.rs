//! The live sessions, the caps on them and idle-session reaping.

use std::collections::BTreeMap;
use std::ops::Bound;
use std::sync::{Arc, RwLock};
use std::time::Duration;

use uavsim::{Batch, BatchOptions, SimConfig};
use uavsim_proto::v1 as pb;

use crate::auth::Tenant;
use crate::convert;
use crate::error::{Error, Reason, Result};
use crate::ids::show;
use crate::metrics::{Load, Metrics};
use crate::session::{Ownership, Session, SessionOptions, TickHook};

/// Bytes a step reply takes per world at most (13 observations and 13 final
/// observations as F64LE, reward, dt_min, final dt_min, the U8 flags and the
/// U32 step count), used to refuse sessions whose replies would not fit.
pub const REPLY_BYTES_PER_WORLD: usize = 2 * 13 * 8 + 3 * 8 + 4 + 4;
/// Slack for field tags and headers in a reply.
const REPLY_OVERHEAD_BYTES: usize = 1024;
/// Longest session label, bytes (labels are kept for the session's life).
pub const MAX_LABEL_BYTES: usize = 1024;
/// Most settings overrides in one CreateSession.
pub const MAX_SETTINGS: usize = 256;
/// ListSessions' page size when the request names none.
pub const DEFAULT_PAGE_SIZE: usize = 100;
/// ListSessions' largest page.
pub const MAX_PAGE_SIZE: usize = 1000;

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

    /// Validates `req`, builds its batch and registers the new session as
    /// `tenant`'s.
    pub fn create(&self, req: &pb::CreateSessionRequest, tenant: &Tenant) -> Result<Arc<Session>> {
        self.check_serving()?;
        let scenario = convert::scenario_from_pb(req.scenario)?;
        let autoreset = convert::autoreset_from_pb(req.autoreset)?;
        let scaling = convert::scaling_from_pb(req.observation_scaling)?;
        let mut agent_roles = Vec::with_capacity(req.agent_roles.len());
        for (i, &r) in req.agent_roles.iter().enumerate() {
            agent_roles.push(convert::role_from_pb(&format!("agent_roles[{i}]"), r)?);
        }
        if req.label.len() > MAX_LABEL_BYTES {
            return Err(Error::invalid(
                "label",
                format!(
                    "{} bytes is longer than {MAX_LABEL_BYTES} bytes",
                    req.label.len()
                ),
            ));
        }
        if req.settings.len() > MAX_SETTINGS {
            return Err(Error::invalid(
                "settings",
                format!(
                    "{} overrides are more than {MAX_SETTINGS}",
                    req.settings.len()
                ),
            ));
        }
        let n = req.num_worlds as usize;
        if n == 0 {
            return Err(Error::invalid("num_worlds", "must be at least 1"));
        }
        if req.first_world_index.checked_add(n as u64).is_none() {
            return Err(Error::invalid(
                "first_world_index",
                format!(
                    "{} + num_worlds {n} overflows a u64 world index",
                    req.first_world_index
                ),
            ));
        }
        if n > self.limits.max_worlds_per_session {
            return Err(Error::refused(
                Reason::ServerLimit,
                format!(
                    "num_worlds: {n} exceeds the server's max_worlds_per_session of {}",
                    self.limits.max_worlds_per_session
                ),
            ));
        }
        let reply_bytes = n * REPLY_BYTES_PER_WORLD + REPLY_OVERHEAD_BYTES;
        if reply_bytes > self.limits.max_message_bytes {
            return Err(Error::refused(Reason::ServerLimit, format!(
                "num_worlds: a step reply for {n} worlds takes up to {reply_bytes} bytes, over the max message size of {} bytes",
                self.limits.max_message_bytes
            )));
        }
        // Sorted so that the error for a bad setting does not depend on map order.
        let mut settings: Vec<(&str, &str)> = req
            .settings
            .iter()
            .map(|(k, v)| (k.as_str(), v.as_str()))
            .collect();
        settings.sort_unstable();
        let cfg = SimConfig::default()
            .with_overrides(settings)
            .map_err(uavsim::SimError::from)?;
        if self.len() >= self.limits.max_sessions {
            return Err(self.too_many());
        }
        let mut opts = BatchOptions::new(scenario, n, req.seed);
        opts.autoreset = autoreset;
        opts.scaling = scaling;
        opts.agent_roles = agent_roles;
        opts.first_world_index = req.first_world_index;
        if self.total_worlds() + n > self.limits.max_total_worlds {
            return Err(self.too_many_worlds(n));
        }
        self.check_quota(
            &self.sessions.read().unwrap_or_else(|e| e.into_inner()),
            tenant,
            n,
        )?;
        let batch = Batch::new(cfg, opts)?;
        let hook = self
            .tick_hook
            .read()
            .unwrap_or_else(|e| e.into_inner())
            .clone();
        let session = Arc::new(Session::owned(
            batch,
            req.label.clone(),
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
        self.check_quota(&map, tenant, n)?;
        map.insert(session.id().to_string(), Arc::clone(&session));
        if let Some(m) = &self.metrics {
            m.sessions_created.inc();
        }
        Ok(session)
    }

    /// Refuses `n` more worlds, or one more session, over `tenant`'s quota.
    fn check_quota(
        &self,
        map: &BTreeMap<String, Arc<Session>>,
        tenant: &Tenant,
        n: usize,
    ) -> Result<()> {
        if tenant.max_sessions.is_none() && tenant.max_worlds.is_none() {
            return Ok(());
        }
        let own = map
            .values()
            .filter(|s| *s.ownership().tenant == *tenant.name);
        let (sessions, worlds) = own.fold((0, 0), |(c, w), s| (c + 1, w + s.num_worlds()));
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

    fn check_serving(&self) -> Result<()> {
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
            .ok_or_else(|| {
                Error::refused(Reason::SessionNotFound, format!("no session {}", show(id)))
            })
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

    /// One page of the sessions `tenant` may see (all for an admin), in id
    /// order after `page_token`, and the token of the next page (empty on
    /// the last). `page_size` 0 means [`DEFAULT_PAGE_SIZE`].
    pub fn list_page(
        &self,
        tenant: &Tenant,
        page_size: usize,
        page_token: &str,
    ) -> Result<(Vec<Arc<Session>>, String)> {
        let size = match page_size {
            0 => DEFAULT_PAGE_SIZE,
            n if n > MAX_PAGE_SIZE => {
                return Err(Error::invalid(
                    "page_size",
                    format!("{n} is more than {MAX_PAGE_SIZE}"),
                ))
            }
            n => n,
        };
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
        Ok((page, next))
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
            .ok_or_else(|| {
                Error::refused(Reason::SessionNotFound, format!("no session {}", show(id)))
            })?;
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
