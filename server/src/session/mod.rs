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
//! disconnecting aborts the pending tick (ABORTED). A tick whose cost
//! ([`uavsim::TickCost`]) is within the inline budget runs inline under the
//! session's lock; a dearer one on the fair tick pool ([`crate::pool`]),
//! where the sim fans its worlds out over the cores, so the async runtime
//! never stalls.
//!
//! A session with a single agent role and a step cheap enough to run
//! inline has nobody to wait for: [`Session::step_single`] steps it at once,
//! with the same checks and errors, without the barrier's channel and from
//! reused buffers (the zero-allocation hot path).
//!
//! The session speaks the sim's types and the edge's checked ones
//! ([`crate::edge`]); its only protocol contact is the reply encoder
//! ([`crate::reply`]). Layout: this file holds the session, its agents and
//! its closing; `barrier.rs` the submit/wait/run of ticks and the fast
//! path; `tick.rs` the tick's data; `meta.rs` the lock-free part and the
//! spec; `ownership.rs` the credentials.

mod barrier;
mod meta;
mod ownership;
mod states;
mod tenancy;
mod tick;

use std::sync::{Arc, Mutex, MutexGuard, TryLockError};
use std::time::Duration;

use tokio_util::sync::CancellationToken;
use uavsim::{Batch, Role, TickCost};

use crate::error::{Error, Reason, Result};
use crate::ids::new_id;
use crate::metrics::Metrics;
use crate::reply::StepEncoder;
use crate::shared::SharedResults;
use crate::viewer::ViewTap;

pub use meta::{SessionInfo, SessionSpec};
pub use ownership::Ownership;
pub use tick::TickKind;

use meta::Meta;
use tick::PendingTick;

/// Called with the session's label before each tick's simulation work, on
/// the thread that runs it: lets in-process tests make a session panic or
/// stall. Not reachable from the network.
pub type TickHook = Arc<dyn Fn(&str) + Send + Sync>;

/// An agent holding a role.
struct Agent {
    id: String,
    /// The tenant that joined it: only its calls reach this agent.
    tenant: Arc<str>,
    /// Fired when the agent leaves (stops its disconnect watcher).
    left: CancellationToken,
}

/// What the session's lock guards.
struct State {
    /// `None` only while a tick runs on rayon's pool.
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
    encoder: StepEncoder,
}

/// How a session behaves (from the server's settings).
#[derive(Clone, Copy, Debug)]
pub struct SessionOptions {
    /// How long an arrival waits for its partner.
    pub barrier_deadline: Duration,
    /// Ticks of at most this many work units ([`uavsim::TickCost`]) run
    /// inline on the async runtime; dearer ones on the tick pool ([`crate::pool`]).
    pub inline_max_cost: u64,
}

/// A session of N worlds and up to two agents.
pub struct Session {
    id: String,
    label: String,
    ownership: Ownership,
    meta: Meta,
    hook: Option<TickHook>,
    spec: SessionSpec,
    agent_roles: Vec<Role>,
    num_worlds: usize,
    /// What one step costs (fixed by the session's settings).
    step_cost: TickCost,
    opts: SessionOptions,
    metrics: Option<Arc<Metrics>>,
    state: Mutex<State>,
    /// Per-role reply buffers of the barrier path (locked only while a tick
    /// builds its replies, inline or on rayon's pool).
    encoders: Mutex<[StepEncoder; 2]>,
    /// The web viewer's feed (and the episode count).
    view: ViewTap,
    /// The agents' shared step-results regions (dropped with the session).
    shared: SharedResults,
}

impl std::fmt::Debug for Session {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Session")
            .field("id", &self.id)
            .field("num_worlds", &self.num_worlds)
            .finish_non_exhaustive()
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
        Self {
            id: new_id("s"),
            label,
            ownership,
            meta: Meta::new(),
            hook,
            spec: SessionSpec::of(&batch),
            agent_roles: batch.agent_roles().to_vec(),
            num_worlds: batch.num_worlds(),
            step_cost: batch.step_cost(),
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
            view: ViewTap::default(),
            shared: SharedResults::default(),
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
    /// The web viewer's feed of this session.
    pub fn view(&self) -> &ViewTap {
        &self.view
    }
    /// The session's spec.
    pub fn spec(&self) -> &SessionSpec {
        &self.spec
    }
    /// Number of worlds N.
    pub fn num_worlds(&self) -> usize {
        self.num_worlds
    }
    /// What one step of the session costs.
    pub fn step_cost(&self) -> &TickCost {
        &self.step_cost
    }
    /// Observations per role and world (13 in 2-D, 27 in 3-D).
    pub fn observation_size(&self) -> usize {
        self.spec.observation.names.len()
    }
    /// Actions per role and world (2 in 2-D, 4 in 3-D).
    pub fn action_size(&self) -> usize {
        self.spec.action_names.len()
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
        self.meta.is_closed()
    }

    /// The session's description, read without the session's lock.
    pub fn info(&self) -> SessionInfo<'_> {
        SessionInfo {
            id: &self.id,
            label: &self.label,
            spec: &self.spec,
            joined_roles: self
                .spec_roles()
                .filter(|&r| self.meta.is_joined(r))
                .collect(),
            ticks: self.meta.ticks(),
            idle: self.meta.idle_for(),
        }
    }

    /// The agent roles, evader first.
    fn spec_roles(&self) -> impl Iterator<Item = Role> + '_ {
        [Role::Evader, Role::Interceptor]
            .into_iter()
            .filter(|r| self.agent_roles.contains(r))
    }

    /// Refuses a request to a closed session; takes the state so that it is
    /// asked under the lock, where closing happens.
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
    /// when it leaves. The agent is the session's own tenant's.
    pub fn join(&self, role: Role, credential: &str) -> Result<(String, CancellationToken)> {
        self.join_as(role, credential, &self.ownership.tenant)
    }

    /// [`Session::join`] for an agent of `tenant`.
    pub fn join_as(
        &self,
        role: Role,
        credential: &str,
        tenant: &Arc<str>,
    ) -> Result<(String, CancellationToken)> {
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
            tenant: Arc::clone(tenant),
            left: left.clone(),
        });
        st.departed[role.index()] = false;
        self.meta.set_joined(role, true);
        self.meta.touch();
        Ok((id, left))
    }

    /// The token fired when `agent_id` leaves, disconnects or the session
    /// closes (the doorbell closes its sockets on it); `None`: no such agent.
    pub fn agent_left(&self, agent_id: &str) -> Option<CancellationToken> {
        let st = self.lock();
        st.agents
            .iter()
            .flatten()
            .find(|a| a.id == agent_id)
            .map(|a| a.left.clone())
    }

    /// The agents' shared step-results regions ([`crate::shared`]).
    pub fn shared(&self) -> &SharedResults {
        &self.shared
    }

    /// Ok when `agent_id` holds a role of this session, else NOT_FOUND.
    pub fn check_agent(&self, agent_id: &str) -> Result<()> {
        self.role_of(&self.lock(), agent_id).map(|_| ())
    }

    /// The role `agent_id` holds, or NOT_FOUND.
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
            .ok_or_else(|| self.no_agent(agent_id))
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
            // Its region goes with it: nobody else may use it, and it counts
            // against its tenant's cap.
            self.shared.remove(&agent.id);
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
        self.meta.set_closed();
        let mut st = self.lock();
        self.close_locked(&mut st, why);
    }

    fn close_locked(&self, st: &mut State, why: &str) {
        self.meta.set_closed();
        self.view.close();
        self.shared.clear();
        self.meta.clear_joined();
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
}

/// `roles` as messages list them.
fn role_list(roles: &[Role]) -> String {
    roles
        .iter()
        .map(|r| r.to_string())
        .collect::<Vec<_>>()
        .join(", ")
}
