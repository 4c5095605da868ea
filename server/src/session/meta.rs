//! What is known of a session without taking its lock: the atomics behind
//! the idle clock, the tick count and the joined roles, and the spec fixed
//! at creation. The registry, the reaper and List/GetSession read these,
//! so a busy session never blocks them.

use std::sync::atomic::{AtomicBool, AtomicU64, AtomicU8, Ordering};
use std::time::{Duration, Instant};

use uavsim::{Batch, BatchOptions, ObservationSpec, Role};

/// A session's description, fixed at its creation (the protocol's
/// SessionSpec, in the sim's terms).
#[derive(Clone, Debug)]
pub struct SessionSpec {
    /// How the batch was built: scenario, N, seed, autoreset, scaling, agent
    /// roles, first world index.
    pub options: BatchOptions,
    /// Every role of the scenario and whether an agent (not the baseline
    /// pilot) flies it.
    pub roles: Vec<(Role, bool)>,
    /// Names, units, bounds and scales of each role's observation array.
    pub observation: ObservationSpec,
    /// Names of each role's actions, in order.
    pub action_names: &'static [&'static str],
    /// Simulated seconds per step.
    pub control_period: f64,
    /// The settings in force, as JSON (rendered once: List/GetSession send it often).
    pub config_json: String,
}

impl SessionSpec {
    /// The spec of `batch`.
    pub fn of(batch: &Batch) -> Self {
        let mut options = batch.options().clone();
        options.num_worlds = batch.num_worlds();
        Self {
            options,
            roles: batch
                .roles()
                .iter()
                .map(|&r| (r, batch.is_agent_role(r)))
                .collect(),
            observation: batch.observation_spec().clone(),
            action_names: batch.action_names(),
            control_period: batch.config().control_period,
            config_json: batch.config().to_json(),
        }
    }
}

/// A live session as GetSession and ListSessions describe it.
#[derive(Clone, Debug)]
pub struct SessionInfo<'a> {
    /// The session's id.
    pub id: &'a str,
    /// Its label.
    pub label: &'a str,
    /// Its spec.
    pub spec: &'a SessionSpec,
    /// The agent roles that have an agent now, evader first.
    pub joined_roles: Vec<Role>,
    /// Ticks completed.
    pub ticks: u64,
    /// Time since the session was last used.
    pub idle: Duration,
}

/// The lock-free part of a session's state (written under its lock).
#[derive(Debug)]
pub(super) struct Meta {
    created: Instant,
    /// Milliseconds after `created` of the last use.
    last_used_ms: AtomicU64,
    ticks: AtomicU64,
    /// Bit [`Role::index`] set while that role has an agent.
    joined: AtomicU8,
    closed: AtomicBool,
}

impl Meta {
    /// A session created now: unused, no ticks, nobody joined, open.
    pub(super) fn new() -> Self {
        Self {
            created: Instant::now(),
            last_used_ms: AtomicU64::new(0),
            ticks: AtomicU64::new(0),
            joined: AtomicU8::new(0),
            closed: AtomicBool::new(false),
        }
    }
    /// Restarts the idle clock.
    pub(super) fn touch(&self) {
        let ms = self.created.elapsed().as_millis() as u64;
        self.last_used_ms.store(ms, Ordering::Release);
    }
    /// Time since the last [`Meta::touch`].
    pub(super) fn idle_for(&self) -> Duration {
        let now = self.created.elapsed();
        now.saturating_sub(Duration::from_millis(
            self.last_used_ms.load(Ordering::Acquire),
        ))
    }
    /// Ticks completed.
    pub(super) fn ticks(&self) -> u64 {
        self.ticks.load(Ordering::Acquire)
    }
    /// Records that tick `n` completed.
    pub(super) fn set_ticks(&self, n: u64) {
        self.ticks.store(n, Ordering::Release);
    }
    /// Whether `role` has an agent now.
    pub(super) fn is_joined(&self, role: Role) -> bool {
        self.joined.load(Ordering::Acquire) & (1 << role.index()) != 0
    }
    /// Marks `role` as held or free.
    pub(super) fn set_joined(&self, role: Role, on: bool) {
        let bit = 1u8 << role.index();
        if on {
            self.joined.fetch_or(bit, Ordering::AcqRel);
        } else {
            self.joined.fetch_and(!bit, Ordering::AcqRel);
        }
    }
    /// True once the session was closed.
    pub(super) fn is_closed(&self) -> bool {
        self.closed.load(Ordering::Acquire)
    }
    /// Marks the session closed.
    pub(super) fn set_closed(&self) {
        self.closed.store(true, Ordering::Release);
    }
    /// Marks every role free (the session closed).
    pub(super) fn clear_joined(&self) {
        self.joined.store(0, Ordering::Release);
    }
}
