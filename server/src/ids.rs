//! Opaque, unique, hard-to-guess ids for sessions and agents.

use std::collections::hash_map::RandomState;
use std::hash::{BuildHasher, Hasher};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::OnceLock;

static COUNTER: AtomicU64 = AtomicU64::new(1);
static KEY: OnceLock<RandomState> = OnceLock::new();

/// A new id `"{prefix}{counter}-{16 hex digits}"`: the counter makes it
/// unique within the process, the keyed hash makes it hard to guess.
pub fn new_id(prefix: &str) -> String {
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let mut h = KEY.get_or_init(RandomState::new).build_hasher();
    h.write_u64(n);
    format!("{prefix}{n}-{:016x}", h.finish())
}

/// A hard-to-guess 64-bit value (a shared region's token).
pub fn new_token() -> u64 {
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let mut h = KEY.get_or_init(RandomState::new).build_hasher();
    h.write_u64(n);
    h.write_u8(0x5e);
    h.finish()
}

/// `id` as error messages show it: quoted, and cut to 64 characters so that
/// a huge id cannot blow up a status message (sent as an HTTP/2 header).
pub fn show(id: &str) -> String {
    const MAX: usize = 64;
    if id.chars().count() <= MAX {
        format!("{id:?}")
    } else {
        let head: String = id.chars().take(MAX).collect();
        format!("{head:?}... ({} bytes)", id.len())
    }
}

/// A new secret `"{prefix}{32 hex digits}"`: 128 bits of a keyed hash of a
/// process-unique counter, the key drawn from the OS at first use.
pub fn new_secret(prefix: &str) -> String {
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let key = KEY.get_or_init(RandomState::new);
    let half = |tag: u64| {
        let mut h = key.build_hasher();
        h.write_u64(tag);
        h.write_u64(n);
        h.finish()
    };
    format!("{prefix}{:016x}{:016x}", half(1), half(2))
}
