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

use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use tokio::sync::oneshot;
use tokio_util::sync::CancellationToken;
use uavsim::{Batch, Role};
use uavsim_proto::v1 as pb;

use crate::convert;
use crate::error::{Error, Result};
use crate::ids::new_id;
use crate::metrics::Metrics;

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
    pending: Option<PendingTick>,
    ticks: u64,
    last_used: Instant,
    closed: bool,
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

/// A session of N worlds and up to two agents.
pub struct Session {
    id: String,
    label: String,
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
    /// A new session around `batch`; every world awaits its first reset.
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
        let spec = convert::session_spec(&batch);
        Self {
            id: new_id("s"),
            label,
            spec,
            agent_roles: batch.agent_roles().to_vec(),
            num_worlds: batch.num_worlds(),
            opts,
            metrics,
            state: Mutex::new(State {
                batch: Some(batch),
                agents: [None, None],
                pending: None,
                ticks: 0,
                last_used: Instant::now(),
                closed: false,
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

    /// How long since the session was last used.
    pub fn idle_for(&self) -> Duration {
        self.lock().last_used.elapsed()
    }

    /// True while a tick is being collected or run.
    pub fn busy(&self) -> bool {
        Self::in_tick(&self.lock())
    }

    fn in_tick(st: &State) -> bool {
        st.pending.is_some() || st.batch.is_none()
    }

    /// True once the session was closed (by a client, the reaper, shutdown
    /// or a failed tick).
    pub fn is_closed(&self) -> bool {
        self.lock().closed
    }

    /// The session's description.
    pub fn info(&self) -> pb::SessionInfo {
        let st = self.lock();
        let joined_roles = self
            .spec_roles()
            .filter(|r| st.agents[r.index()].is_some())
            .map(|r| convert::role_to_pb(r) as i32)
            .collect();
        pb::SessionInfo {
            session_id: self.id.clone(),
            spec: Some(self.spec.clone()),
            joined_roles,
            ticks: st.ticks,
            label: self.label.clone(),
            idle_ms: st.last_used.elapsed().as_millis() as u64,
        }
    }

    fn spec_roles(&self) -> impl Iterator<Item = Role> + '_ {
        [Role::Evader, Role::Interceptor]
            .into_iter()
            .filter(|r| self.agent_roles.contains(r))
    }

    fn check_open(&self, st: &State) -> Result<()> {
        if st.closed {
            return Err(Error::NotFound(format!("session {} is closed", self.id)));
        }
        Ok(())
    }

    /// Takes `role` and returns the new agent's id and a token fired when it leaves.
    pub fn join(&self, role: Role) -> Result<(String, CancellationToken)> {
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
            return Err(Error::AlreadyExists(format!(
                "role {role} of session {} is already taken",
                self.id
            )));
        }
        let id = new_id("a");
        let left = CancellationToken::new();
        st.agents[role.index()] = Some(Agent {
            id: id.clone(),
            left: left.clone(),
        });
        st.last_used = Instant::now();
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
                Error::NotFound(format!(
                    "agent {} has not joined session {}",
                    crate::ids::show(agent_id),
                    self.id
                ))
            })
    }

    /// Gives `agent_id`'s role back; a partner waiting in a tick gets ABORTED.
    pub fn leave(&self, agent_id: &str) -> Result<()> {
        let mut st = self.lock();
        self.check_open(&st)?;
        let role = self.role_of(&st, agent_id)?;
        self.remove_agent(&mut st, role, "left the session");
        st.last_used = Instant::now();
        Ok(())
    }

    /// Treats `agent_id` as having left because its connection closed.
    pub fn disconnected(&self, agent_id: &str) {
        let mut st = self.lock();
        if st.closed {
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
                    let _ = a.tx.send(Err(Error::Aborted(msg)));
                }
            }
        }
    }

    /// Closes the session if it has been idle for longer than `ttl` and no
    /// tick is being collected or run, deciding and closing under one lock;
    /// true when it closed it.
    pub fn close_if_idle(&self, ttl: Duration, why: &str) -> bool {
        let mut st = self.lock();
        if st.closed || st.last_used.elapsed() <= ttl || Self::in_tick(&st) {
            return false;
        }
        self.close_locked(&mut st, why);
        true
    }

    /// Closes the session: pending arrivals get ABORTED with `why`.
    pub fn close(&self, why: &str) {
        let mut st = self.lock();
        self.close_locked(&mut st, why);
    }

    fn close_locked(&self, st: &mut State, why: &str) {
        st.closed = true;
        for agent in st.agents.iter_mut().filter_map(Option::take) {
            agent.left.cancel();
        }
        if let Some(tick) = st.pending.take() {
            for a in tick.arrivals.into_iter().flatten() {
                let _ =
                    a.tx.send(Err(Error::Aborted(format!("session {} {why}", self.id))));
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
            st.last_used = Instant::now();
            let role = self.role_of(&st, agent_id)?;
            let next_tick = st.ticks + 1;
            let Some(batch) = st.batch.as_ref() else {
                // The tick this agent took part in is still running.
                return Err(Error::FailedPrecondition(format!(
                    "{role} already took part in tick {}, which is still running",
                    st.ticks + 1
                )));
            };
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
                    return Err(Error::FailedPrecondition(format!(
                        "{role} already sent its {} for tick {next_tick}; waiting for {}",
                        tick.kind.name(),
                        self.missing(&st, tick)
                    )));
                }
                if tick.kind.name() != kind.name() {
                    return Err(Error::FailedPrecondition(format!(
                        "tick {next_tick} is a {} (sent by the partner); a {} cannot join it",
                        tick.kind.name(),
                        kind.name()
                    )));
                }
                if tick.kind != kind {
                    return Err(Error::FailedPrecondition(format!(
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
        st.last_used = Instant::now();
        let role = self.role_of(st, agent_id)?;
        let State {
            batch,
            scratch,
            ticks,
            ..
        } = st;
        let batch = batch.as_mut().ok_or_else(|| {
            Error::FailedPrecondition(format!(
                "{role} already took part in tick {}, which is still running",
                *ticks + 1
            ))
        })?;
        convert::decode_f64le_into("actions", actions_le, expected, &mut scratch.actions)?;
        batch.validate_actions(&scratch.actions)?;
        // step_prevalidated checks the resets itself, before anything changes.
        batch.step_prevalidated(&[scratch.actions.as_slice()])?;
        *ticks += 1;
        self.count(&TickKind::Step);
        Ok(scratch.encoder.step_response(batch, role, *ticks))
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
                    return Err(Error::DeadlineExceeded(format!(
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
            Err(Error::Aborted(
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

    /// Runs a complete tick: inline for small batches, else on the blocking pool.
    fn run_tick(self: &Arc<Self>, st: &mut MutexGuard<'_, State>, tick: PendingTick) {
        let tick_no = st.ticks + 1;
        if self.num_worlds <= self.opts.inline_step_max_worlds {
            let batch = st.batch.as_mut().expect("batch present");
            let replies = execute(batch, &self.agent_roles, &tick, tick_no, &self.encoders);
            if replies.is_ok() {
                st.ticks = tick_no;
                self.count(&tick.kind);
            }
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
                let replies = execute(
                    &mut batch,
                    &worker.agent_roles,
                    &tick,
                    tick_no,
                    &worker.encoders,
                );
                (batch, tick, replies)
            })
            .await;
            match joined {
                Ok((batch, tick, replies)) => {
                    {
                        let mut st = session.lock();
                        st.batch = Some(batch);
                        if replies.is_ok() {
                            st.ticks = tick_no;
                            session.count(&tick.kind);
                        }
                        st.last_used = Instant::now();
                    }
                    deliver(tick, replies);
                }
                Err(e) => {
                    tracing::error!(session_id = %session.id, "tick panicked: {e}; closing the session");
                    session.close("failed: the simulation panicked");
                }
            }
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
