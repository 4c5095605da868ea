//! Where a tick's simulation work runs, chosen by its cost
//! ([`uavsim::TickCost`]) before it runs.
//!
//! - A tick of at most the inline budget runs where it arrived, on a tokio
//!   worker: tens of microseconds, cheaper than any hand-off.
//! - A dearer one goes to the tick pool: rayon's threads, one per core,
//!   where the sim fans its worlds out. The pool runs as many ticks at once
//!   as it has threads and takes them in fair order: the next is the oldest
//!   tick of the tenant served least so far, by cost (start-time fair
//!   queuing, the weighted form of deficit round-robin), so one tenant's
//!   long ticks cannot hold back another's. Within a tenant, sessions take
//!   turns in arrival order: a session has at most one tick queued.
//! - The pool's threads run at a lower OS priority ([`lower_priority`]), so
//!   that inline ticks and the transport keep their latency beside them.

use std::collections::{HashMap, VecDeque};
use std::sync::{Arc, Mutex, OnceLock};

/// A tick's work, run once on the pool.
pub type Job = Box<dyn FnOnce() + Send + 'static>;

/// One tenant's queued ticks and the cost it was served.
#[derive(Default)]
struct TenantQueue {
    /// Cost served so far, on the pool's virtual clock.
    served: u128,
    jobs: VecDeque<(u64, Job)>,
}

#[derive(Default)]
struct Queues {
    running: usize,
    /// The start tag of the tick last begun: a tenant that was idle starts
    /// here, so that idleness banks no credit.
    clock: u128,
    tenants: HashMap<Arc<str>, TenantQueue>,
    queued: usize,
}

/// The fair queue in front of rayon's pool (see the module docs).
pub struct TickPool {
    queues: Mutex<Queues>,
    max_running: usize,
}

impl std::fmt::Debug for TickPool {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TickPool")
            .field("max_running", &self.max_running)
            .finish_non_exhaustive()
    }
}

impl TickPool {
    /// A pool that runs at most `max_running` ticks at once.
    pub fn new(max_running: usize) -> Self {
        Self {
            queues: Mutex::default(),
            max_running: max_running.max(1),
        }
    }

    /// The process's pool over rayon's global threads (rayon's pool is
    /// process-wide, so its queue is too).
    pub fn global() -> &'static Arc<TickPool> {
        static POOL: OnceLock<Arc<TickPool>> = OnceLock::new();
        POOL.get_or_init(|| Arc::new(TickPool::new(rayon::current_num_threads())))
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Queues> {
        // Nothing here panics while holding the lock; a poisoned one is whole.
        self.queues.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Ticks waiting for a thread now.
    pub fn queued(&self) -> usize {
        self.lock().queued
    }

    /// Queues `job`, a tick of `cost` units of `tenant`, and starts it when
    /// its turn comes. The job must not panic (a rayon job's panic aborts
    /// the process): the session catches its tick's panics inside.
    pub fn submit(self: &Arc<Self>, tenant: &Arc<str>, cost: u64, job: Job) {
        let mut q = self.lock();
        let clock = q.clock;
        let t = q.tenants.entry(Arc::clone(tenant)).or_default();
        if t.jobs.is_empty() {
            t.served = t.served.max(clock);
        }
        t.jobs.push_back((cost.max(1), job));
        q.queued += 1;
        self.dispatch(q);
    }

    /// Starts queued ticks while threads are free, least-served tenant first.
    fn dispatch(self: &Arc<Self>, mut q: std::sync::MutexGuard<'_, Queues>) {
        while q.running < self.max_running {
            let Some(name) = q
                .tenants
                .iter()
                .filter(|(_, t)| !t.jobs.is_empty())
                .min_by_key(|(_, t)| t.served)
                .map(|(name, _)| Arc::clone(name))
            else {
                break;
            };
            let t = q.tenants.get_mut(&name).expect("a tenant just found");
            let (cost, job) = t.jobs.pop_front().expect("a queued job");
            let start = t.served;
            t.served += u128::from(cost);
            q.clock = q.clock.max(start);
            q.queued -= 1;
            q.running += 1;
            // Tenants with nothing queued and no debt carry nothing forward.
            let clock = q.clock;
            q.tenants
                .retain(|_, t| !t.jobs.is_empty() || t.served > clock);
            let pool = Arc::clone(self);
            rayon::spawn(move || {
                job();
                pool.finished();
            });
        }
    }

    fn finished(self: &Arc<Self>) {
        let mut q = self.lock();
        q.running -= 1;
        self.dispatch(q);
    }
}

/// Lowers the calling thread's OS priority by `nice` steps (Linux; a no-op
/// elsewhere or when refused, which only costs the inline ticks latency).
pub fn lower_priority(nice: i32) {
    #[cfg(target_os = "linux")]
    {
        let tid = rustix::thread::gettid();
        let now = rustix::process::getpriority_process(Some(tid)).unwrap_or(0);
        let _ = rustix::process::setpriority_process(Some(tid), (now + nice).min(19));
    }
    #[cfg(not(target_os = "linux"))]
    let _ = nice;
}

/// Builds rayon's global pool with its threads at `nice` (once per process;
/// false when the pool already existed, e.g. built by a test).
pub fn init_global(nice: i32) -> bool {
    rayon::ThreadPoolBuilder::new()
        .thread_name(|i| format!("uavsim-tick-{i}"))
        .start_handler(move |_| lower_priority(nice))
        .build_global()
        .is_ok()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::mpsc;

    /// With one thread busy, the queued ticks of a tenant with one cheap tick
    /// start before the second of a tenant whose first tick was dear.
    #[test]
    fn the_least_served_tenant_goes_first() {
        let pool = Arc::new(TickPool::new(1));
        let (gate_tx, gate_rx) = mpsc::channel::<()>();
        let (order_tx, order_rx) = mpsc::channel::<&'static str>();
        let (a, b): (Arc<str>, Arc<str>) = ("a".into(), "b".into());
        // Holds the only slot until released.
        pool.submit(
            &a,
            1_000_000,
            Box::new(move || {
                gate_rx.recv().unwrap();
            }),
        );
        for (tenant, cost, name) in [(&a, 1_000_000, "a2"), (&a, 10, "a3"), (&b, 10, "b1")] {
            let tx = order_tx.clone();
            pool.submit(tenant, cost, Box::new(move || tx.send(name).unwrap()));
        }
        assert_eq!(pool.queued(), 3);
        gate_tx.send(()).unwrap();
        let order: Vec<_> = (0..3).map(|_| order_rx.recv().unwrap()).collect();
        assert_eq!(order, ["b1", "a2", "a3"]);
    }
}
