//! The data of the tick barrier: what a tick is, the arrivals it collects,
//! and running a complete tick on the batch and handing out its replies.
//! The session decides when (see `barrier.rs`); this module only does.

use std::sync::Mutex;

use tokio::sync::oneshot;
use uavsim::{Batch, Role};

use crate::error::Result;
use crate::reply::{reset_response, Reply, StepEncoder};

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
    /// "step" or "reset", as messages and metrics name it.
    pub(super) fn name(&self) -> &'static str {
        match self {
            TickKind::Step => "step",
            TickKind::Reset { .. } => "reset",
        }
    }
}

/// One agent's part of a pending tick.
pub(super) struct Arrival {
    /// Tells this arrival from a later one of the same role (withdrawal).
    pub(super) ticket: u64,
    /// N x 2 actions for a step, empty for a reset.
    pub(super) actions: Vec<f64>,
    /// Where the agent's reply goes.
    pub(super) tx: oneshot::Sender<Result<Reply>>,
}

/// The tick being collected.
pub(super) struct PendingTick {
    /// What the tick does; a later arrival must bring the same.
    pub(super) kind: TickKind,
    /// By [`Role::index`].
    pub(super) arrivals: [Option<Arrival>; 2],
}

/// Each role's reply, by [`Role::index`].
pub(super) type Replies = [Option<Reply>; 2];

/// Steps or resets the batch and builds each agent role's view.
pub(super) fn execute(
    batch: &mut Batch,
    agent_roles: &[Role],
    tick: &PendingTick,
    tick_no: u64,
    encoders: &Mutex<[StepEncoder; 2]>,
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
                replies[r.index()] = Some(Reply::Reset(reset_response(batch, r, tick_no)));
            }
        }
    }
    Ok(replies)
}

/// Hands each arrival its reply, or every arrival the tick's error.
pub(super) fn deliver(tick: PendingTick, replies: Result<Replies>) {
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
