//! A warning that the network can repeat at will (a refused connection,
//! say) logged at most once per interval, with the count of those left out,
//! so that a connect loop cannot flood the log.

use std::fmt::Display;
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// How often one [`LogEvery`] logs at most.
pub const LOG_EVERY: Duration = Duration::from_secs(5);

/// One throttled warning; share it (`&self`) between the tasks that hit it.
#[derive(Debug)]
pub struct LogEvery {
    what: &'static str,
    every: Duration,
    state: Mutex<State>,
}

#[derive(Debug)]
struct State {
    last: Option<Instant>,
    suppressed: u64,
}

impl LogEvery {
    /// A warning starting with `what`, logged at most once per [`LOG_EVERY`].
    pub const fn new(what: &'static str) -> Self {
        Self::every(what, LOG_EVERY)
    }

    /// A warning starting with `what`, logged at most once per `every`.
    pub const fn every(what: &'static str, every: Duration) -> Self {
        Self {
            what,
            every,
            state: Mutex::new(State {
                last: None,
                suppressed: 0,
            }),
        }
    }

    /// Logs `what: detail` unless it was logged within the interval; then
    /// only counts it (the next line says how many were left out).
    pub fn hit(&self, detail: impl Display) {
        let now = Instant::now();
        let mut st = self.state.lock().unwrap_or_else(|e| e.into_inner());
        if st.last.is_some_and(|t| now.duration_since(t) < self.every) {
            st.suppressed += 1;
            return;
        }
        let suppressed = std::mem::take(&mut st.suppressed);
        st.last = Some(now);
        drop(st);
        tracing::warn!(
            repeats_since_last_log = suppressed,
            "{}: {detail}",
            self.what
        );
    }
}
