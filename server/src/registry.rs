//! The live sessions, the caps on them and idle-session reaping.

use std::collections::HashMap;
use std::sync::{Arc, RwLock};
use std::time::Duration;

use uavsim::{Batch, BatchOptions, SimConfig};
use uavsim_proto::v1 as pb;

use crate::convert;
use crate::error::{Error, Result};
use crate::ids::show;
use crate::metrics::Metrics;
use crate::session::{Session, SessionOptions};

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
#[derive(Debug)]
pub struct Registry {
    limits: RegistryLimits,
    sessions: RwLock<HashMap<String, Arc<Session>>>,
    metrics: Option<Arc<Metrics>>,
    /// Set by [`Registry::close_all`]: from then on every request gets UNAVAILABLE.
    shutting_down: std::sync::atomic::AtomicBool,
}

impl Registry {
    /// An empty registry with `limits`.
    pub fn new(limits: RegistryLimits) -> Self {
        Self::with_metrics(limits, None)
    }

    /// An empty registry with `limits` that counts into `metrics`.
    pub fn with_metrics(limits: RegistryLimits, metrics: Option<Arc<Metrics>>) -> Self {
        Self {
            limits,
            sessions: RwLock::new(HashMap::new()),
            metrics,
            shutting_down: std::sync::atomic::AtomicBool::new(false),
        }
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

    /// Validates `req`, builds its batch and registers the new session.
    pub fn create(&self, req: &pb::CreateSessionRequest) -> Result<Arc<Session>> {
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
            return Err(Error::ResourceExhausted(format!(
                "num_worlds: {n} exceeds the server's max_worlds_per_session of {}",
                self.limits.max_worlds_per_session
            )));
        }
        let reply_bytes = n * REPLY_BYTES_PER_WORLD + REPLY_OVERHEAD_BYTES;
        if reply_bytes > self.limits.max_message_bytes {
            return Err(Error::ResourceExhausted(format!(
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
        let batch = Batch::new(cfg, opts)?;
        let session = Arc::new(Session::with_metrics(
            batch,
            req.label.clone(),
            self.limits.session,
            self.metrics.clone(),
        ));
        let mut map = self.sessions.write().unwrap_or_else(|e| e.into_inner());
        if map.len() >= self.limits.max_sessions {
            return Err(self.too_many());
        }
        let live: usize = map.values().map(|s| s.num_worlds()).sum();
        if live + n > self.limits.max_total_worlds {
            return Err(self.too_many_worlds(n));
        }
        map.insert(session.id().to_string(), Arc::clone(&session));
        if let Some(m) = &self.metrics {
            m.sessions_created.inc();
        }
        Ok(session)
    }

    fn too_many_worlds(&self, n: usize) -> Error {
        Error::ResourceExhausted(format!(
            "num_worlds: {n} more worlds would exceed the server's max_total_worlds of {} over all sessions",
            self.limits.max_total_worlds
        ))
    }

    fn too_many(&self) -> Error {
        Error::ResourceExhausted(format!(
            "the server already hosts its maximum of {} sessions",
            self.limits.max_sessions
        ))
    }

    fn check_serving(&self) -> Result<()> {
        if self
            .shutting_down
            .load(std::sync::atomic::Ordering::Acquire)
        {
            return Err(Error::Unavailable(
                "the server is shutting down; its sessions are closed".into(),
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
            .ok_or_else(|| Error::NotFound(format!("no session {}", show(id))))
    }

    /// Every live session.
    pub fn list(&self) -> Vec<Arc<Session>> {
        let mut v: Vec<Arc<Session>> = self
            .sessions
            .read()
            .unwrap_or_else(|e| e.into_inner())
            .values()
            .cloned()
            .collect();
        v.sort_by(|a, b| a.id().cmp(b.id()));
        v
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
            .ok_or_else(|| Error::NotFound(format!("no session {}", show(id))))?;
        session.close(why);
        Ok(())
    }

    /// Closes every session (at shutdown).
    pub fn close_all(&self, why: &str) {
        self.shutting_down
            .store(true, std::sync::atomic::Ordering::Release);
        let all: Vec<Arc<Session>> = self
            .sessions
            .write()
            .unwrap_or_else(|e| e.into_inner())
            .drain()
            .map(|(_, s)| s)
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
    /// Under the registry's write lock, each idle check and close happens
    /// under the session's own lock ([`Session::close_if_idle`]) and the
    /// session leaves the map at once: a request that arrives in between
    /// keeps its session, and no closed session stays visible.
    pub fn reap_idle(&self, ttl: Duration) -> Vec<String> {
        // Lock order: registry, then session. Nothing takes the registry's
        // lock while holding a session's.
        let mut reaped = Vec::new();
        let mut map = self.sessions.write().unwrap_or_else(|e| e.into_inner());
        map.retain(|id, s| {
            if s.close_if_idle(ttl, "was closed by the server after being idle") {
                reaped.push(id.clone());
                false
            } else {
                !s.is_closed()
            }
        });
        drop(map);
        if let Some(m) = &self.metrics {
            m.sessions_reaped.inc_by(reaped.len() as u64);
        }
        reaped
    }
}
