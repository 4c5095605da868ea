//! When ticks happen: an agent's arrival at the barrier ([`Session::submit`]),
//! its wait for the partner, the run of a complete tick (inline or on the
//! tick pool, by its cost) and the single-agent fast path ([`Session::step_single`]).

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::{Arc, MutexGuard};

use tokio::sync::oneshot;
use uavsim::{Batch, Role};

use super::tick::{deliver, execute, Arrival, PendingTick, Replies, TickKind};
use super::{Session, State};
use crate::edge::Actions;
use crate::error::{Error, Reason, Result};
use crate::pool::TickPool;
use crate::reply::Reply;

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
    /// tick barrier has nobody to wait for, so this skips its channel,
    /// decodes `actions` into a reused buffer and builds the reply from
    /// reused buffers (no heap allocation in this crate per step once warm).
    /// Checks and errors are those of [`Session::submit`].
    ///
    /// `None` when the session needs the general path: two agent roles, or
    /// a step dear enough to run on the tick pool.
    pub fn step_single(&self, agent_id: &str, actions: Actions<'_>) -> Option<Result<Reply>> {
        if self.agent_roles.len() != 1 || self.step_cost.units() > self.opts.inline_max_cost {
            return None;
        }
        let mut guard = self.lock();
        if guard.pending.is_some() {
            return None;
        }
        Some(self.step_single_locked(&mut guard, agent_id, actions))
    }

    fn step_single_locked(
        &self,
        st: &mut State,
        agent_id: &str,
        actions: Actions<'_>,
    ) -> Result<Reply> {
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
        actions.decode_into(&mut scratch.actions);
        batch_ref.validate_actions(&scratch.actions)?;
        let hook = self.hook.as_deref();
        let label = self.label.as_str();
        let stepped = catch_unwind(AssertUnwindSafe(|| {
            if let Some(h) = hook {
                h(label);
            }
            // step_prevalidated checks the resets itself, before anything changes.
            batch_ref.step_prevalidated(&[scratch.actions.as_slice()])?;
            self.view.observe(batch_ref, tick_no, true);
            Ok(scratch.encoder.step_response(batch_ref, role, tick_no))
        }));
        match stepped {
            Ok(Ok(reply)) => {
                self.meta.set_ticks(tick_no);
                self.count(&TickKind::Step);
                Ok(Reply::Step(reply))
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
            let replies = execute(batch, &self.agent_roles, tick, tick_no, &self.encoders);
            if replies.is_ok() {
                self.view
                    .observe(batch, tick_no, tick.kind == TickKind::Step);
            }
            replies
        }))
        .ok()
    }

    /// What `kind` costs on this session, in work units.
    fn tick_units(&self, kind: &TickKind) -> u64 {
        match kind {
            TickKind::Step => self.step_cost.units(),
            TickKind::Reset { mask, .. } => {
                let worlds = mask.as_ref().map_or(self.num_worlds, |m| {
                    m.iter().filter(|&&reset| reset).count()
                });
                let o = &self.spec.options;
                uavsim::TickCost::reset(o.scenario, o.dimensions, worlds).units()
            }
        }
    }

    /// Runs a complete tick: inline when its cost is within the inline
    /// budget, else on the fair tick pool ([`crate::pool`]).
    fn run_tick(self: &Arc<Self>, st: &mut MutexGuard<'_, State>, tick: PendingTick) {
        let tick_no = self.meta.ticks() + 1;
        let units = self.tick_units(&tick.kind);
        if units <= self.opts.inline_max_cost {
            let batch = st.batch.as_mut().expect("batch present");
            let replies = match self.execute_guarded(batch, &tick, tick_no) {
                Some(r) => r,
                None => Err(self.panicked(st)),
            };
            if replies.is_ok() {
                self.meta.set_ticks(tick_no);
                self.count(&tick.kind);
            }
            // A long tick is use to its end: the idle clock starts now.
            self.meta.touch();
            deliver(tick, replies);
            return;
        }
        let batch = st.batch.take().expect("batch present");
        let session = Arc::clone(self);
        // On rayon's pool, where the sim fans out: `Batch::step` then splits
        // its worlds from a worker (no thread blocked on the pool, nobody
        // else to wake), and the job itself puts the batch back and answers,
        // so the batch returns even if every waiting caller is cancelled.
        let tenant = Arc::clone(&self.ownership().tenant);
        TickPool::global().submit(
            &tenant,
            units,
            Box::new(move || {
                // rayon aborts the process on a job's panic; the tick's own
                // panics are caught inside, this guards its bookkeeping.
                let done = catch_unwind(AssertUnwindSafe(|| {
                    session.finish_tick(batch, tick, tick_no)
                }));
                if done.is_err() {
                    session.close("failed: its tick's bookkeeping panicked");
                }
            }),
        );
    }

    /// Runs a tick taken off the async runtime, puts the batch back and
    /// answers the tick's agents.
    fn finish_tick(&self, mut batch: Batch, tick: PendingTick, tick_no: u64) {
        let replies = self.execute_guarded(&mut batch, &tick, tick_no);
        let replies = {
            let mut st = self.lock();
            st.batch = Some(batch);
            let replies = match replies {
                Some(r) => r,
                None => Err(self.panicked(&mut st)),
            };
            if replies.is_ok() {
                self.meta.set_ticks(tick_no);
                self.count(&tick.kind);
            }
            self.meta.touch();
            replies
        };
        deliver(tick, replies);
    }
}
