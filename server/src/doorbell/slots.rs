//! Who may hold a doorbell socket: connections still owing their hello
//! have a small pool of their own (the longest-waiting silent one is closed
//! to make room for a new one), so that idle or unauthenticated sockets
//! cannot keep agents out; a hello'd socket takes one of the server's slots
//! and one of its agent's.
//!
//! A connection that has sent bytes is speaking: an honest client sends its
//! hello as it connects, so a flood of silent sockets evicts only its own.
//! Only when every place holds a speaking connection does the oldest go.

use std::collections::{HashMap, VecDeque};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

use tokio::sync::{OwnedSemaphorePermit, Semaphore};
use tokio_util::sync::CancellationToken;

use crate::error::{Error, Reason, Result};

/// The doorbell's slots (see the module docs).
pub(super) struct Slots {
    pending_max: usize,
    /// Connections owing their hello, oldest first, with the token that
    /// closes each and whether it has sent anything yet.
    pending: Mutex<VecDeque<(u64, CancellationToken, Arc<AtomicBool>)>>,
    next: AtomicU64,
    bound: Arc<Semaphore>,
    bound_max: usize,
    per_agent: usize,
    /// Hello'd sockets by (session, agent).
    agents: Mutex<HashMap<(String, String), usize>>,
}

impl Slots {
    /// `pending_max` connections owing a hello, `bound_max` hello'd ones,
    /// `per_agent` of those for one agent.
    pub(super) fn new(pending_max: usize, bound_max: usize, per_agent: usize) -> Arc<Self> {
        Arc::new(Self {
            pending_max: pending_max.max(1),
            pending: Mutex::new(VecDeque::new()),
            next: AtomicU64::new(0),
            bound: Arc::new(Semaphore::new(bound_max.max(1))),
            bound_max: bound_max.max(1),
            per_agent: per_agent.max(1),
            agents: Mutex::new(HashMap::new()),
        })
    }

    /// A pending slot for a new connection (`speaking` when it has sent
    /// bytes already); when all are taken, the longest-waiting silent
    /// connection (or, with none, the longest-waiting) is closed for it
    /// (then `true`).
    pub(super) fn pending(self: &Arc<Self>, speaking: bool) -> (PendingSlot, bool) {
        let id = self.next.fetch_add(1, Ordering::Relaxed);
        let evict = CancellationToken::new();
        let spoke = Arc::new(AtomicBool::new(speaking));
        let mut q = self.pending.lock().unwrap_or_else(|e| e.into_inner());
        let evicted = q.len() >= self.pending_max;
        if evicted {
            let victim = q
                .iter()
                .position(|(_, _, spoke)| !spoke.load(Ordering::Acquire))
                .unwrap_or(0);
            if let Some((_, token, _)) = q.remove(victim) {
                token.cancel();
            }
        }
        q.push_back((id, evict.clone(), Arc::clone(&spoke)));
        let slot = PendingSlot {
            id,
            evicted: evict,
            speaking: spoke,
            slots: Arc::clone(self),
        };
        (slot, evicted)
    }

    /// A slot for a hello'd socket of `agent_id` in `session_id`, or
    /// RESOURCE_EXHAUSTED (the agent's share or the server's is taken).
    pub(super) fn bind(self: &Arc<Self>, session_id: &str, agent_id: &str) -> Result<BoundSlot> {
        let key = (session_id.to_string(), agent_id.to_string());
        let mut agents = self.agents.lock().unwrap_or_else(|e| e.into_inner());
        if agents.get(&key).copied().unwrap_or(0) >= self.per_agent {
            return Err(Error::refused(
                Reason::ServerLimit,
                format!(
                    "agent {agent_id} holds its {} doorbell sockets already; close one",
                    self.per_agent
                ),
            ));
        }
        let Ok(permit) = Arc::clone(&self.bound).try_acquire_owned() else {
            return Err(Error::refused(
                Reason::ServerLimit,
                format!(
                    "the doorbell holds its maximum of {} sockets; step over gRPC",
                    self.bound_max
                ),
            ));
        };
        *agents.entry(key.clone()).or_insert(0) += 1;
        Ok(BoundSlot {
            _permit: permit,
            key,
            slots: Arc::clone(self),
        })
    }
}

/// A connection's place among those owing a hello; given back on drop.
pub(super) struct PendingSlot {
    id: u64,
    /// Fired when a newer connection took this one's place.
    pub(super) evicted: CancellationToken,
    /// Set once the connection has sent bytes: it is then evicted last.
    speaking: Arc<AtomicBool>,
    slots: Arc<Slots>,
}

impl PendingSlot {
    /// Marks the connection as speaking (its first bytes came).
    pub(super) fn spoke(&self) {
        self.speaking.store(true, Ordering::Release);
    }
}

impl Drop for PendingSlot {
    fn drop(&mut self) {
        let mut q = self.slots.pending.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(i) = q.iter().position(|(id, _, _)| *id == self.id) {
            q.remove(i);
        }
    }
}

/// A hello'd socket's slots, the server's and its agent's; given back on drop.
pub(super) struct BoundSlot {
    _permit: OwnedSemaphorePermit,
    key: (String, String),
    slots: Arc<Slots>,
}

impl Drop for BoundSlot {
    fn drop(&mut self) {
        let mut agents = self.slots.agents.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(n) = agents.get_mut(&self.key) {
            *n -= 1;
            if *n == 0 {
                agents.remove(&self.key);
            }
        }
    }
}
