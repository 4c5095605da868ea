//! A session's tap for the web viewer: after each tick the session offers
//! its batch, and the tap copies a [`Frame`] of the first worlds into a
//! `tokio::sync::watch` channel, but only while a viewer listens and at most
//! [`FRAME_INTERVAL`] apart. A watch channel keeps the latest value only, so
//! a slow or stuck browser loses frames and the tick never waits for it.

use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use serde::Serialize;
use tokio::sync::watch;
use uavsim::{Batch, Outcome, Role};

/// Worlds a frame shows at most (the first ones of the batch).
pub const MAX_VIEW_WORLDS: usize = 64;

/// Frames go out at most this often (20 per second).
pub const FRAME_INTERVAL: Duration = Duration::from_millis(50);

/// One world in a frame. Positions are (x, H) in metres, angles in radians.
#[derive(Clone, Debug, Default, Serialize, PartialEq)]
pub struct WorldView {
    /// The evader UAV: x, H, inclination beta.
    pub evader: [f32; 3],
    /// The interceptor (the scripted one or the second UAV): x, H, heading
    /// or inclination; absent in fly_to_point.
    pub interceptor: Option<[f32; 3]>,
    /// The target point D and its required velocity v_D: x, H, vx, vy.
    pub target: [f32; 4],
    /// Episodes this world has begun.
    pub episode: u64,
    /// How this world's last ended episode ended, in snake case, counted
    /// at every step while a viewer watches ("running": none seen yet).
    pub last: Outcome,
    /// Simulated seconds into the episode.
    pub t: f32,
}

/// What a viewer sees of a session at one tick.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Frame {
    /// Ticks the session had completed.
    pub tick: u64,
    /// Episodes that had ended over the whole session.
    pub episodes: u64,
    /// Ended episodes of all worlds by outcome, counted since the first
    /// viewer of the session arrived.
    pub outcomes: HashMap<Outcome, u64>,
    /// Worlds in the session (the frame holds at most [`MAX_VIEW_WORLDS`]).
    pub num_worlds: usize,
    /// The first worlds.
    pub worlds: Vec<WorldView>,
    /// True in the last frame, sent when the session closed.
    pub closed: bool,
}

/// The latest frame, or none yet.
pub type Latest = Option<Arc<Frame>>;

/// A session's feed to its viewers.
#[derive(Debug)]
pub struct ViewTap {
    tx: watch::Sender<Latest>,
    born: Instant,
    /// Milliseconds after `born` of the last frame sent (`u64::MAX`: none).
    last_ms: AtomicU64,
    /// Episodes ended over the session's life (counted at every step).
    episodes: AtomicU64,
    /// Ticks seen, for the closing frame.
    tick: AtomicU64,
    /// What viewers are told of ended episodes (kept while watched).
    ended: Mutex<Ended>,
}

/// Ended episodes, as a viewer sees them.
#[derive(Debug, Default)]
struct Ended {
    /// By outcome, over all worlds.
    tally: HashMap<Outcome, u64>,
    /// The last outcome of each shown world.
    last: Vec<Outcome>,
}

impl Default for ViewTap {
    fn default() -> Self {
        Self {
            tx: watch::Sender::new(None),
            born: Instant::now(),
            last_ms: AtomicU64::new(u64::MAX),
            episodes: AtomicU64::new(0),
            tick: AtomicU64::new(0),
            ended: Mutex::default(),
        }
    }
}

impl ViewTap {
    /// Called after each completed tick, under the session's lock: counts the
    /// episodes a step ended and, when a viewer listens and the last frame
    /// is old enough, publishes a new one. Costs two atomic loads when
    /// nobody watches (plus the O(N) episode count of a step).
    pub fn observe(&self, batch: &Batch, tick: u64, stepped: bool) {
        if stepped {
            let ended = batch.outcomes().iter().filter(|o| o.is_done()).count() as u64;
            self.episodes.fetch_add(ended, Ordering::Relaxed);
        }
        self.tick.store(tick, Ordering::Relaxed);
        if self.tx.receiver_count() == 0 {
            return;
        }
        let shown = batch.num_worlds().min(MAX_VIEW_WORLDS);
        // Uncontended: observe runs under the session's lock.
        let mut ended = self.ended.lock().unwrap_or_else(|e| e.into_inner());
        ended.last.resize(shown, Outcome::Running);
        if stepped {
            for (i, &o) in batch.outcomes().iter().enumerate() {
                if o.is_done() {
                    *ended.tally.entry(o).or_default() += 1;
                    if i < shown {
                        ended.last[i] = o;
                    }
                }
            }
        }
        let now_ms = self.born.elapsed().as_millis() as u64;
        let last = self.last_ms.load(Ordering::Relaxed);
        if last != u64::MAX && now_ms.saturating_sub(last) < FRAME_INTERVAL.as_millis() as u64 {
            return;
        }
        self.last_ms.store(now_ms, Ordering::Relaxed);
        let frame = Frame {
            tick,
            episodes: self.episodes(),
            outcomes: ended.tally.clone(),
            num_worlds: batch.num_worlds(),
            worlds: (0..shown)
                .map(|i| world_view(batch, i, ended.last[i]))
                .collect(),
            closed: false,
        };
        drop(ended);
        self.tx.send_replace(Some(Arc::new(frame)));
    }

    /// Episodes ended over the session's life.
    pub fn episodes(&self) -> u64 {
        self.episodes.load(Ordering::Relaxed)
    }

    /// A receiver of this session's frames; it sees the latest one at once.
    pub fn subscribe(&self) -> watch::Receiver<Latest> {
        let mut rx = self.tx.subscribe();
        rx.mark_changed();
        // The next tick publishes without waiting out the interval.
        self.last_ms.store(u64::MAX, Ordering::Relaxed);
        rx
    }

    /// Tells every viewer that the session closed (a last, empty frame).
    pub fn close(&self) {
        if self.tx.receiver_count() == 0 {
            return;
        }
        self.tx.send_replace(Some(Arc::new(Frame {
            tick: self.tick.load(Ordering::Relaxed),
            episodes: self.episodes(),
            outcomes: HashMap::new(),
            num_worlds: 0,
            worlds: Vec::new(),
            closed: true,
        })));
    }
}

fn world_view(batch: &Batch, i: usize, last: Outcome) -> WorldView {
    if let Some(w) = batch.world3(i) {
        // A 3-D world shows in its x-H plane (the page draws that plane),
        // the UAV's tilt as the angle of its thrust axis there.
        let (e, d) = (w.uav(), w.target());
        let axis = e.thrust_axis();
        return WorldView {
            evader: [
                e.pos.x as f32,
                e.pos.z as f32,
                (-axis.x).atan2(axis.z) as f32,
            ],
            interceptor: if batch.roles().contains(&Role::Interceptor) {
                let m = w.uav_of(Role::Interceptor);
                let axis = m.thrust_axis();
                Some([
                    m.pos.x as f32,
                    m.pos.z as f32,
                    (-axis.x).atan2(axis.z) as f32,
                ])
            } else {
                w.scripted().map(|m| {
                    let h = m.heading;
                    [m.pos.x as f32, m.pos.z as f32, h.z.atan2(h.x) as f32]
                })
            },
            target: [
                d.pos.x as f32,
                d.pos.z as f32,
                d.vel.x as f32,
                d.vel.z as f32,
            ],
            episode: w.episode(),
            last,
            t: w.time() as f32,
        };
    }
    let Some(w) = batch.world(i) else {
        return WorldView::default();
    };
    let e = w.uav(Role::Evader);
    let interceptor = if batch.roles().contains(&Role::Interceptor) {
        let m = w.uav(Role::Interceptor);
        Some([m.x as f32, m.h as f32, m.beta as f32])
    } else {
        w.scripted()
            .map(|m| [m.x as f32, m.h as f32, m.heading as f32])
    };
    let d = w.target();
    WorldView {
        evader: [e.x as f32, e.h as f32, e.beta as f32],
        interceptor,
        target: [
            d.pos[0] as f32,
            d.pos[1] as f32,
            d.vel[0] as f32,
            d.vel[1] as f32,
        ],
        episode: w.episode(),
        last,
        t: w.time() as f32,
    }
}
