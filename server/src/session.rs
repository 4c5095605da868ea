//! One session: a [`uavsim::Batch`], the agents that joined its roles and
//! the tick barrier that makes two agents step (or reset) together.
//!
//! # The tick barrier
//!
//! A tick is one step or one reset of the whole batch. It completes when
//! every agent role of the session has submitted: each arrival is validated
//! on the spot (a bad request is refused and nothing is stored), stored, and
//! the last arrival runs the tick. Every agent then receives its own role's
//! view. An arrival that waits longer than the barrier deadline is withdrawn
//! and gets DEADLINE_EXCEEDED with nothing advanced; a partner leaving or
//! disconnecting aborts the pending tick (ABORTED). Small batches are stepped
//! inline under the session's lock; large ones on tokio's blocking pool (the
//! sim itself fans out over rayon), so the async runtime never stalls.
//!
//! A session with a single agent role and a batch small enough to step
//! inline has nobody to wait for: [`Session::step_single`] steps it at once,
//! with the same checks and errors, without the barrier's channel and from
//! reused buffers (the zero-allocation hot path).

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicU8, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, TryLockError};
use std::time::{Duration, Instant};

use tokio::sync::oneshot;
use tokio_util::sync::CancellationToken;
use uavsim::{Batch, Role};
use uavsim_proto::v1 as pb;

use crate::auth::constant_time_eq;
use crate::convert;
use crate::error::{Error, Reason, Result};
use crate::ids::{new_id, new_secret};
use crate::metrics::Metrics;

/// Called with the session's label before each tick's simulation work, on
/// the thread that runs it: lets in-process tests make a session panic or
/// stall. Not reachable from the network.
pub type TickHook = Arc<dyn Fn(&str) + Send + Sync>;

/// What one agent receives when its tick completes.
// Not boxed: a reply is built once and moved once, and a Box would cost an
// allocation per agent and tick.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug)]
pub enum Reply {
    /// The agent's view of a step tick.
    Step(pb::StepResponse),
    /// The agent's view of a reset tick.
    Reset(pb::ResetResponse),
}

/// The kind of a tick; two arrivals join the same tick only if these match.
#[derive(Clone, Debug, PartialEq)]
pub enum TickKind {
    /// A step (each agent brings its own actions).
    Step,
    /// A reset of `mask` (all worlds when `None`) with an optional new seed.
    Reset {
        /// Worlds to reset, or all.
        mask: Option<Vec<bool>>,
        /// A new seed for them.
        seed: Option<u64>,
    },
}

impl TickKind {
    fn name(&self) -> &'static str {
        match self {
            TickKind::Step => "step",
            TickKind::Reset { .. } => "reset",
        }
    }
}

/// One agent's part of a pending tick.
struct Arrival {
    ticket: u64,
    actions: Vec<f64>,
    tx: oneshot::Sender<Result<Reply>>,
}

/// The tick being collected.
struct PendingTick {
    kind: TickKind,
    arrivals: [Option<Arrival>; 2],
}

/// An agent holding a role.
struct Agent {
    id: String,
    /// Fired when the agent leaves (stops its disconnect watcher).
    left: CancellationToken,
}

struct State {
    /// `None` only while a tick runs on the blocking pool.
    batch: Option<Batch>,
    agents: [Option<Agent>; 2],
    /// Set when a role's agent left or disconnected, cleared when one joins
    /// it again: a tick cannot complete until then, so arrivals fail at once.
    departed: [bool; 2],
    pending: Option<PendingTick>,
    next_ticket: u64,
    /// Reused buffers of [`Session::step_single`].
    scratch: Scratch,
}

/// The single-agent hot path's buffers, kept between steps so that a step
/// allocates nothing in this crate once they have grown to size.
#[derive(Debug, Default)]
struct Scratch {
    actions: Vec<f64>,
    encoder: convert::StepEncoder,
}

/// How a session behaves (from the server's settings).
#[derive(Clone, Copy, Debug)]
pub struct SessionOptions {
    /// How long an arrival waits for its partner.
    pub barrier_deadline: Duration,
    /// Batches of at most this many worlds step inline on the async runtime.
    pub inline_step_max_worlds: usize,
}

/// What the registry, the reaper and List/GetSession read without taking
/// the session's lock (written under it), so that a busy session never
/// blocks them.
#[derive(Debug)]
struct Meta {
    created: Instant,
    /// Milliseconds after `created` of the last use.
    last_used_ms: AtomicU64,
    ticks: AtomicU64,
    /// Bit [`Role::index`] set while that role has an agent.
    joined: AtomicU8,
    closed: AtomicBool,
}

impl Meta {
    fn touch(&self) {
        let ms = self.created.elapsed().as_millis() as u64;
        self.last_used_ms.store(ms, Ordering::Release);
    }
    fn idle_for(&self) -> Duration {
        let now = self.created.elapsed();
        now.saturating_sub(Duration::from_millis(
            self.last_used_ms.load(Ordering::Acquire),
        ))
    }
    fn ticks(&self) -> u64 {
        self.ticks.load(Ordering::Acquire)
    }
    fn set_joined(&self, role: Role, on: bool) {
        let bit = 1u8 << role.index();
        if on {
            self.joined.fetch_or(bit, Ordering::AcqRel);
        } else {
            self.joined.fetch_and(!bit, Ordering::AcqRel);
        }
    }
}

/// Who may do what with a session: the tenant that created it (the bearer
/// token's name), the owner's token and the partner's join secret.
#[derive(Clone, Debug)]
pub struct Ownership {
    /// The creating tenant's name.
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
    fn is_owner(&self, token: &str) -> bool {
        constant_time_eq(token.as_bytes(), self.owner_token.as_bytes())
    }
    fn may_join(&self, credential: &str) -> bool {
        // Both compared, so the time taken does not tell which one matched.
        let owner = self.is_owner(credential);
        let partner = constant_time_eq(credential.as_bytes(), self.join_secret.as_bytes());
        owner | partner
    }
}

/// A session of N worlds and up to two agents.
pub struct Session {
    id: String,
    label: String,
    ownership: Ownership,
    meta: Meta,
    hook: Option<TickHook>,
    spec: pb::SessionSpec,
    agent_roles: Vec<Role>,
    num_worlds: usize,
    opts: SessionOptions,
    metrics: Option<Arc<Metrics>>,
    state: Mutex<State>,
    /// Per-role reply buffers of the barrier path (locked only while a tick
    /// builds its replies, inline or on the blocking pool).
    encoders: Mutex<[convert::StepEncoder; 2]>,
}

impl std::fmt::Debug for Session {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Session")
            .field("id", &self.id)
            .field("num_worlds", &self.num_worlds)
            .finish_non_exhaustive()
    }
}

/// Withdraws an arrival from the pending tick if its future is dropped (the
/// client cancelled or the deadline passed) before the tick ran.
struct ArrivalGuard<'a> {
    session: &'a Session,
    role: Role,
    ticket: u64,
    armed: bool,
}

impl Drop for ArrivalGuard<'_> {
    fn drop(&mut self) {
        if self.armed {
            self.session.withdraw(self.role, self.ticket);
        }
    }
}

impl Session {
    /// A new session around `batch` of the unnamed tenant; every world
    /// awaits its first reset.
    pub fn new(batch: Batch, label: String, opts: SessionOptions) -> Self {
        Self::with_metrics(batch, label, opts, None)
    }

    /// Like [`Session::new`], counting its ticks and world-steps into `metrics`.
    pub fn with_metrics(
        batch: Batch,
        label: String,
        opts: SessionOptions,
        metrics: Option<Arc<Metrics>>,
    ) -> Self {
        Self::owned(batch, label, opts, metrics, Ownership::new("".into()), None)
    }

    /// A session owned by `ownership`'s tenant, counting into `metrics` and
    /// calling `hook` before each tick.
    pub fn owned(
        batch: Batch,
        label: String,
        opts: SessionOptions,
        metrics: Option<Arc<Metrics>>,
        ownership: Ownership,
        hook: Option<TickHook>,
    ) -> Self {
        let spec = convert::session_spec(&batch);
        Self {
            id: new_id("s"),
            label,
            ownership,
            meta: Meta {
                created: Instant::now(),
                last_used_ms: AtomicU64::new(0),
                ticks: AtomicU64::new(0),
                joined: AtomicU8::new(0),
                closed: AtomicBool::new(false),
            },
            hook,
            spec,
            agent_roles: batch.agent_roles().to_vec(),
            num_worlds: batch.num_worlds(),
            opts,
            metrics,
            state: Mutex::new(State {
                batch: Some(batch),
                agents: [None, None],
                departed: [false; 2],
                pending: None,
                next_ticket: 0,
                scratch: Scratch::default(),
            }),
            encoders: Mutex::default(),
        }
    }

    fn lock(&self) -> MutexGuard<'_, State> {
        // A panic while holding the lock leaves consistent-enough state:
        // the worst case is a lost tick, reported as an error.
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The session's id.
    pub fn id(&self) -> &str {
        &self.id
    }
    /// The session's label.
    pub fn label(&self) -> &str {
        &self.label
    }
    /// The session's owner and credentials.
    pub fn ownership(&self) -> &Ownership {
        &self.ownership
    }
    /// Refuses `token` unless it is the owner's.
    pub fn check_owner(&self, token: &str) -> Result<()> {
        if self.ownership.is_owner(token) {
            return Ok(());
        }
        Err(Error::refused(
            Reason::BadCredential,
            format!(
                "owner_token: {} for session {}; only the session's creator may close it",
                if token.is_empty() {
                    "is required"
                } else {
                    "is not the owner's"
                },
                self.id
            ),
        ))
    }
    /// The session's spec.
    pub fn spec(&self) -> &pb::SessionSpec {
        &self.spec
    }
    /// Number of worlds N.
    pub fn num_worlds(&self) -> usize {
        self.num_worlds
    }
    /// The roles that must submit for a tick to complete.
    pub fn agent_roles(&self) -> &[Role] {
        &self.agent_roles
    }

    /// How long since the session was last used (no lock taken).
    pub fn idle_for(&self) -> Duration {
        self.meta.idle_for()
    }

    /// True while a tick is being collected or run, or the session's lock
    /// is held (never waits for it).
    pub fn busy(&self) -> bool {
        match self.state.try_lock() {
            Ok(st) => Self::in_tick(&st),
            Err(TryLockError::Poisoned(e)) => Self::in_tick(&e.into_inner()),
            Err(TryLockError::WouldBlock) => true,
        }
    }

    fn in_tick(st: &State) -> bool {
        st.pending.is_some() || st.batch.is_none()
    }

    /// True once the session was closed (by a client, the reaper, shutdown
    /// or a failed tick).
    pub fn is_closed(&self) -> bool {
        self.meta.closed.load(Ordering::Acquire)
    }

    /// The session's description, read without the session's lock.
    pub fn info(&self) -> pb::SessionInfo {
        let joined = self.meta.joined.load(Ordering::Acquire);
        let joined_roles = self
            .spec_roles()
            .filter(|r| joined & (1 << r.index()) != 0)
            .map(|r| convert::role_to_pb(r) as i32)
            .collect();
        pb::SessionInfo {
            session_id: self.id.clone(),
            spec: Some(self.spec.clone()),
            joined_roles,
            ticks: self.meta.ticks(),
            label: self.label.clone(),
            idle_ms: self.meta.idle_for().as_millis() as u64,
        }
    }

    fn spec_roles(&self) -> impl Iterator<Item = Role> + '_ {
        [Role::Evader, Role::Interceptor]
            .into_iter()
            .filter(|r| self.agent_roles.contains(r))
    }

    fn check_open(&self, _st: &State) -> Result<()> {
        if self.is_closed() {
            return Err(Error::refused(
                Reason::SessionClosed,
                format!("session {} is closed", self.id),
            ));
        }
        Ok(())
    }

    /// Takes `role` for a caller holding `credential` (the owner token or
    /// the join secret) and returns the new agent's id and a token fired
    /// when it leaves.
    pub fn join(&self, role: Role, credential: &str) -> Result<(String, CancellationToken)> {
        if !self.ownership.may_join(credential) {
            return Err(Error::refused(
                Reason::BadCredential,
                format!(
                    "credential: {} for session {}; pass its owner_token or join_secret",
                    if credential.is_empty() {
                        "is required"
                    } else {
                        "is neither the owner token nor the join secret"
                    },
                    self.id
                ),
            ));
        }
        let mut st = self.lock();
        self.check_open(&st)?;
        if !self.agent_roles.contains(&role) {
            return Err(Error::invalid(
                "role",
                format!(
                    "{role} is not an agent role of session {} (agent roles: {})",
                    self.id,
                    role_list(&self.agent_roles)
                ),
            ));
        }
        if st.agents[role.index()].is_some() {
            return Err(Error::refused(
                Reason::RoleTaken,
                format!("role {role} of session {} is already taken", self.id),
            ));
        }
        let id = new_id("a");
        let left = CancellationToken::new();
        st.agents[role.index()] = Some(Agent {
            id: id.clone(),
            left: left.clone(),
        });
        st.departed[role.index()] = false;
        self.meta.set_joined(role, true);
        self.meta.touch();
        Ok((id, left))
    }

    fn role_of(&self, st: &State, agent_id: &str) -> Result<Role> {
        if agent_id.is_empty() {
            return Err(Error::invalid("agent_id", "is required"));
        }
        self.spec_roles()
            .find(|r| {
                st.agents[r.index()]
                    .as_ref()
                    .is_some_and(|a| a.id == agent_id)
            })
            .ok_or_else(|| {
                Error::refused(
                    Reason::AgentNotFound,
                    format!(
                        "agent {} has not joined session {}",
                        crate::ids::show(agent_id),
                        self.id
                    ),
                )
            })
    }

    /// Gives `agent_id`'s role back; a partner waiting in a tick gets ABORTED.
    pub fn leave(&self, agent_id: &str) -> Result<()> {
        let mut st = self.lock();
        self.check_open(&st)?;
        let role = self.role_of(&st, agent_id)?;
        self.remove_agent(&mut st, role, "left the session");
        self.meta.touch();
        Ok(())
    }

    /// Treats `agent_id` as having left because its connection closed.
    pub fn disconnected(&self, agent_id: &str) {
        let mut st = self.lock();
        if self.is_closed() {
            return;
        }
        if let Ok(role) = self.role_of(&st, agent_id) {
            tracing::info!(session_id = %self.id, %role, "agent disconnected; treating it as having left");
            self.remove_agent(&mut st, role, "disconnected");
        }
    }

    fn remove_agent(&self, st: &mut State, role: Role, why: &str) {
        if let Some(agent) = st.agents[role.index()].take() {
            agent.left.cancel();
            st.departed[role.index()] = true;
            self.meta.set_joined(role, false);
        }
        if let Some(tick) = st.pending.take() {
            for (i, arrival) in tick.arrivals.into_iter().enumerate() {
                if let Some(a) = arrival {
                    let msg = if i == role.index() {
                        format!("{role} {why} while its {} was pending", tick.kind.name())
                    } else {
                        format!(
                            "partner {role} {why}; the {} tick was abandoned, nothing advanced",
                            tick.kind.name()
                        )
                    };
                    let _ = a.tx.send(Err(Error::refused(Reason::PartnerLeft, msg)));
                }
            }
        }
    }

    /// Closes the session if it has been idle for longer than `ttl` and no
    /// tick is being collected or run, deciding and closing under one lock;
    /// true when it closed it. Never waits: a session whose lock is held is
    /// in use, so not idle.
    pub fn close_if_idle(&self, ttl: Duration, why: &str) -> bool {
        if self.is_closed() || self.meta.idle_for() <= ttl {
            return false;
        }
        let mut st = match self.state.try_lock() {
            Ok(st) => st,
            Err(TryLockError::Poisoned(e)) => e.into_inner(),
            Err(TryLockError::WouldBlock) => return false,
        };
        if self.is_closed() || self.meta.idle_for() <= ttl || Self::in_tick(&st) {
            return false;
        }
        self.close_locked(&mut st, why);
        true
    }

    /// Closes the session: pending arrivals get ABORTED with `why`.
    pub fn close(&self, why: &str) {
        // Marked first, so that requests refuse it while the lock is busy.
        self.meta.closed.store(true, Ordering::Release);
        let mut st = self.lock();
        self.close_locked(&mut st, why);
    }

    fn close_locked(&self, st: &mut State, why: &str) {
        self.meta.closed.store(true, Ordering::Release);
        self.meta.joined.store(0, Ordering::Release);
        for agent in st.agents.iter_mut().filter_map(Option::take) {
            agent.left.cancel();
        }
        if let Some(tick) = st.pending.take() {
            for a in tick.arrivals.into_iter().flatten() {
                let _ = a.tx.send(Err(Error::refused(
                    Reason::SessionAborted,
                    format!("session {} {why}", self.id),
                )));
            }
        }
    }

    /// Removes an arrival that gave up; true when it was still pending.
    fn withdraw(&self, role: Role, ticket: u64) -> bool {
        let mut st = self.lock();
        let Some(tick) = st.pending.as_mut() else {
            return false;
        };
        let slot = &mut tick.arrivals[role.index()];
        if slot.as_ref().is_some_and(|a| a.ticket == ticket) {
            *slot = None;
            if tick.arrivals.iter().all(Option::is_none) {
                st.pending = None;
            }
            // Waiting was use: the idle clock starts again now, so a retry
            // finds its session.
            self.meta.touch();
            true
        } else {
            false
        }
    }

    /// Submits `agent_id`'s part of a tick (`actions` decoded, N x 2, for a
    /// step; empty for a reset) and waits for the tick to complete.
    pub async fn submit(
        self: &Arc<Self>,
        agent_id: &str,
        kind: TickKind,
        actions: Vec<f64>,
    ) -> Result<Reply> {
        let (role, ticket, rx) = {
            let mut st = self.lock();
            self.check_open(&st)?;
            self.meta.touch();
            let role = self.role_of(&st, agent_id)?;
            let next_tick = self.meta.ticks() + 1;
            let Some(batch) = st.batch.as_ref() else {
                // The tick this agent took part in is still running.
                return Err(Error::refused(
                    Reason::TickConflict,
                    format!("{role} already took part in tick {next_tick}, which is still running"),
                ));
            };
            if let Some(gone) = self
                .agent_roles
                .iter()
                .find(|r| **r != role && st.departed[r.index()])
            {
                // Waiting would only run out the barrier deadline.
                return Err(Error::refused(Reason::PartnerLeft, format!(
                    "partner {gone} left or disconnected; tick {next_tick} cannot complete until an agent joins {gone} again"
                )));
            }
            if kind == TickKind::Step {
                batch.validate_actions(&actions)?;
                batch.check_steppable()?;
            } else if let TickKind::Reset { mask: Some(m), .. } = &kind {
                if m.len() != self.num_worlds {
                    return Err(Error::invalid(
                        "mask",
                        format!("expected {} values, got {}", self.num_worlds, m.len()),
                    ));
                }
            }
            if let Some(tick) = &st.pending {
                if tick.arrivals[role.index()].is_some() {
                    return Err(Error::refused(
                        Reason::TickConflict,
                        format!(
                            "{role} already sent its {} for tick {next_tick}; waiting for {}",
                            tick.kind.name(),
                            self.missing(&st, tick)
                        ),
                    ));
                }
                if tick.kind.name() != kind.name() {
                    return Err(Error::refused(
                        Reason::TickConflict,
                        format!(
                            "tick {next_tick} is a {} (sent by the partner); a {} cannot join it",
                            tick.kind.name(),
                            kind.name()
                        ),
                    ));
                }
                if tick.kind != kind {
                    return Err(Error::refused(Reason::TickConflict, format!(
                        "this reset's mask or seed differs from the partner's reset pending in tick {next_tick}"
                    )));
                }
            }
            let ticket = st.next_ticket;
            st.next_ticket += 1;
            let (tx, rx) = oneshot::channel();
            let tick = st.pending.get_or_insert_with(|| PendingTick {
                kind,
                arrivals: [None, None],
            });
            tick.arrivals[role.index()] = Some(Arrival {
                ticket,
                actions,
                tx,
            });
            let complete = self
                .agent_roles
                .iter()
                .all(|r| tick.arrivals[r.index()].is_some());
            if complete {
                let tick = st.pending.take().expect("pending tick");
                self.run_tick(&mut st, tick);
            }
            (role, ticket, rx)
        };
        self.wait(role, ticket, rx).await
    }

    /// Steps a session with a single agent role at once, under the lock: the
    /// tick barrier has nobody to wait for, so this skips its channel and
    /// builds the reply from reused buffers (no heap allocation in this
    /// crate per step once warm). `actions_le` is the request's packed
    /// F64LE array. Checks and errors are those of [`Session::submit`].
    ///
    /// `None` when the session needs the general path: two agent roles, or
    /// a batch large enough to step on the blocking pool.
    pub fn step_single(
        &self,
        agent_id: &str,
        actions_le: &[u8],
    ) -> Option<Result<pb::StepResponse>> {
        if self.agent_roles.len() != 1 || self.num_worlds > self.opts.inline_step_max_worlds {
            return None;
        }
        let expected = self.num_worlds * uavsim::ACTION_SIZE;
        if actions_le.len() != expected * 8 {
            // Refused before the lock, as the general path does.
            return Some(Err(convert::f64le_length_error(
                "actions",
                expected,
                actions_le.len(),
            )));
        }
        let mut guard = self.lock();
        if guard.pending.is_some() {
            return None;
        }
        Some(self.step_single_locked(&mut guard, agent_id, actions_le, expected))
    }

    fn step_single_locked(
        &self,
        st: &mut State,
        agent_id: &str,
        actions_le: &[u8],
        expected: usize,
    ) -> Result<pb::StepResponse> {
        self.check_open(st)?;
        self.meta.touch();
        let role = self.role_of(st, agent_id)?;
        let tick_no = self.meta.ticks() + 1;
        let State { batch, scratch, .. } = st;
        let Some(batch_ref) = batch.as_mut() else {
            return Err(Error::refused(
                Reason::TickConflict,
                format!("{role} already took part in tick {tick_no}, which is still running"),
            ));
        };
        convert::decode_f64le_into("actions", actions_le, expected, &mut scratch.actions)?;
        batch_ref.validate_actions(&scratch.actions)?;
        let hook = self.hook.as_deref();
        let label = self.label.as_str();
        let stepped = catch_unwind(AssertUnwindSafe(|| {
            if let Some(h) = hook {
                h(label);
            }
            // step_prevalidated checks the resets itself, before anything changes.
            batch_ref.step_prevalidated(&[scratch.actions.as_slice()])?;
            Ok(scratch.encoder.step_response(batch_ref, role, tick_no))
        }));
        match stepped {
            Ok(Ok(reply)) => {
                self.meta.ticks.store(tick_no, Ordering::Release);
                self.count(&TickKind::Step);
                Ok(reply)
            }
            Ok(Err(e)) => Err(e),
            Err(_) => Err(self.panicked(st)),
        }
    }

    /// Closes the session after its simulation panicked: the batch may be
    /// half-stepped, so nothing more may be read from it. The server and
    /// its other sessions go on.
    fn panicked(&self, st: &mut State) -> Error {
        tracing::error!(session_id = %self.id, "the simulation panicked; closing the session");
        let why = "failed: the simulation panicked";
        self.close_locked(st, why);
        Error::refused(
            Reason::Internal,
            format!("session {} {why} and was closed", self.id),
        )
    }

    /// Names the roles a pending tick still waits for.
    fn missing(&self, st: &State, tick: &PendingTick) -> String {
        let v: Vec<String> = self
            .agent_roles
            .iter()
            .filter(|r| tick.arrivals[r.index()].is_none())
            .map(|r| {
                if st.agents[r.index()].is_some() {
                    r.to_string()
                } else {
                    format!("{r} (not joined)")
                }
            })
            .collect();
        v.join(", ")
    }

    async fn wait(
        &self,
        role: Role,
        ticket: u64,
        mut rx: oneshot::Receiver<Result<Reply>>,
    ) -> Result<Reply> {
        let mut guard = ArrivalGuard {
            session: self,
            role,
            ticket,
            armed: true,
        };
        let deadline = self.opts.barrier_deadline;
        let first = tokio::time::timeout(deadline, &mut rx).await;
        let outcome = match first {
            Ok(r) => r,
            Err(_) => {
                if self.withdraw(role, ticket) {
                    guard.armed = false;
                    let waiting_for = {
                        let st = self.lock();
                        let missing: Vec<String> = self
                            .agent_roles
                            .iter()
                            .filter(|r| **r != role)
                            .map(|r| {
                                if st.agents[r.index()].is_some() {
                                    r.to_string()
                                } else {
                                    format!("{r} (not joined)")
                                }
                            })
                            .collect();
                        missing.join(", ")
                    };
                    return Err(Error::refused(Reason::BarrierTimeout, format!(
                        "no partner ({waiting_for}) joined the tick within {} ms; nothing advanced and this request was withdrawn, retry",
                        deadline.as_millis()
                    )));
                }
                // The tick already started: its result is on the way.
                rx.await
            }
        };
        guard.armed = false;
        outcome.unwrap_or_else(|_| {
            Err(Error::refused(
                Reason::SessionAborted,
                "the tick was abandoned before it completed".to_string(),
            ))
        })
    }

    fn count(&self, kind: &TickKind) {
        if let Some(m) = &self.metrics {
            m.tick(kind.name());
            if *kind == TickKind::Step {
                m.steps.inc_by(self.num_worlds as u64);
            }
        }
    }

    /// Runs the tick's simulation work, a panic caught and reported as
    /// `None` (the hook runs first, inside the same guard).
    fn execute_guarded(
        &self,
        batch: &mut Batch,
        tick: &PendingTick,
        tick_no: u64,
    ) -> Option<Result<Replies>> {
        catch_unwind(AssertUnwindSafe(|| {
            if let Some(h) = &self.hook {
                h(&self.label);
            }
            execute(batch, &self.agent_roles, tick, tick_no, &self.encoders)
        }))
        .ok()
    }

    /// Runs a complete tick: inline for small batches, else on the blocking pool.
    fn run_tick(self: &Arc<Self>, st: &mut MutexGuard<'_, State>, tick: PendingTick) {
        let tick_no = self.meta.ticks() + 1;
        if self.num_worlds <= self.opts.inline_step_max_worlds {
            let batch = st.batch.as_mut().expect("batch present");
            let replies = match self.execute_guarded(batch, &tick, tick_no) {
                Some(r) => r,
                None => Err(self.panicked(st)),
            };
            if replies.is_ok() {
                self.meta.ticks.store(tick_no, Ordering::Release);
                self.count(&tick.kind);
            }
            // A long tick is use to its end: the idle clock starts now.
            self.meta.touch();
            deliver(tick, replies);
            return;
        }
        let mut batch = st.batch.take().expect("batch present");
        let session = Arc::clone(self);
        // A detached task, so that the batch comes back even if every
        // waiting caller is cancelled.
        tokio::spawn(async move {
            let worker = Arc::clone(&session);
            let joined = tokio::task::spawn_blocking(move || {
                let replies = worker.execute_guarded(&mut batch, &tick, tick_no);
                (batch, tick, replies)
            })
            .await;
            let Ok((batch, tick, replies)) = joined else {
                // Only a cancelled runtime gets here (panics are caught).
                session.close("failed: its tick was lost");
                return;
            };
            let replies = {
                let mut st = session.lock();
                st.batch = Some(batch);
                let replies = match replies {
                    Some(r) => r,
                    None => Err(session.panicked(&mut st)),
                };
                if replies.is_ok() {
                    session.meta.ticks.store(tick_no, Ordering::Release);
                    session.count(&tick.kind);
                }
                session.meta.touch();
                replies
            };
            deliver(tick, replies);
        });
    }
}

/// Each role's reply, by [`Role::index`].
type Replies = [Option<Reply>; 2];

/// Steps or resets the batch and builds each arrival's view.
fn execute(
    batch: &mut Batch,
    agent_roles: &[Role],
    tick: &PendingTick,
    tick_no: u64,
    encoders: &Mutex<[convert::StepEncoder; 2]>,
) -> Result<Replies> {
    let mut replies: Replies = [None, None];
    match &tick.kind {
        TickKind::Step => {
            let mut actions: [&[f64]; 2] = [&[], &[]];
            for (slot, r) in actions.iter_mut().zip(agent_roles) {
                *slot = tick.arrivals[r.index()]
                    .as_ref()
                    .map_or(&[][..], |a| a.actions.as_slice());
            }
            // Every arrival ran `validate_actions` when it came in.
            batch.step_prevalidated(&actions[..agent_roles.len()])?;
            let mut encoders = encoders.lock().unwrap_or_else(|e| e.into_inner());
            for &r in agent_roles {
                replies[r.index()] = Some(Reply::Step(
                    encoders[r.index()].step_response(batch, r, tick_no),
                ));
            }
        }
        TickKind::Reset { mask, seed } => {
            batch.reset(mask.as_deref(), *seed)?;
            for &r in agent_roles {
                replies[r.index()] = Some(Reply::Reset(convert::reset_response(batch, r, tick_no)));
            }
        }
    }
    Ok(replies)
}

fn deliver(tick: PendingTick, replies: Result<Replies>) {
    let arrivals = tick.arrivals;
    match replies {
        Ok(replies) => {
            for (arrival, reply) in arrivals.into_iter().zip(replies) {
                if let (Some(a), Some(reply)) = (arrival, reply) {
                    let _ = a.tx.send(Ok(reply));
                }
            }
        }
        Err(e) => {
            for a in arrivals.into_iter().flatten() {
                let _ = a.tx.send(Err(e.clone()));
            }
        }
    }
}

fn role_list(roles: &[Role]) -> String {
    roles
        .iter()
        .map(|r| r.to_string())
        .collect::<Vec<_>>()
        .join(", ")
}
