//! Step results in shared memory, for a client on the server's own host.
//!
//! A 1,024-world reply is about 130 kB; over HTTP/2 each side spends more
//! CPU moving it than the server spends stepping the worlds. An agent that
//! asks (ShareStepResults) gets a sealed memory file (`memfd`, which nobody
//! can shrink or grow, so the server's writes can never fault), opened by
//! the client read-only through `/proc/<pid>/fd/<fd>`; its unary Steps with
//! `shared_results` then carry only the tick, and the arrays land in the
//! region. The layout is the proto's `ShareStepResultsResponse` comment.
//!
//! Only the server writes a region: once mapped, it is sealed against
//! future writes (`F_SEAL_FUTURE_WRITE`), so another process opening the
//! same `/proc` path read-write can neither `write()` it nor map it
//! writable; the server's own mapping, made first, still works.
//!
//! Each region is held under a [`Lease`] of its tenant's [`RegionQuota`],
//! and lives no longer than its agent: the session drops it when the agent
//! leaves or disconnects and when the session closes.

use std::collections::HashMap;
use std::sync::{Arc, Mutex};

use bytes::Bytes;
use subtle::ConstantTimeEq;
use uavsim_proto::v1 as pb;

use crate::error::{Error, Reason, Result};

/// Regions alive at most in the whole server: each holds a file
/// descriptor, which a flood of sessions must not exhaust.
pub const MAX_REGIONS: usize = 256;

/// Regions one tenant holds at most unless configured
/// ([`crate::ServerConfig::max_regions_per_tenant`]).
pub const DEFAULT_REGIONS_PER_TENANT: usize = 64;

/// How many regions each tenant holds, against one cap for every tenant:
/// one tenant filling the server's [`MAX_REGIONS`] must not leave the
/// others none.
#[derive(Debug)]
pub struct RegionQuota {
    cap: usize,
    held: Mutex<HashMap<Arc<str>, usize>>,
}

impl RegionQuota {
    /// A quota of `cap` regions per tenant.
    pub fn new(cap: usize) -> Arc<Self> {
        Arc::new(Self {
            cap,
            held: Mutex::default(),
        })
    }

    /// One more region for `tenant`, given back when the lease drops; or
    /// RESOURCE_EXHAUSTED (`TENANT_QUOTA`) when it holds its cap.
    pub fn take(self: &Arc<Self>, tenant: &Arc<str>) -> Result<Lease> {
        let mut held = self.lock();
        let n = held.entry(Arc::clone(tenant)).or_default();
        if *n >= self.cap {
            return Err(Error::refused(
                Reason::TenantQuota,
                format!(
                    "this tenant already holds its {} shared step-results regions: \
                     step over the network, or let an agent that shares leave",
                    self.cap
                ),
            ));
        }
        *n += 1;
        Ok(Lease {
            quota: Arc::clone(self),
            tenant: Arc::clone(tenant),
        })
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, HashMap<Arc<str>, usize>> {
        // Counts only change by one under the lock: a poisoned map is whole.
        self.held
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }
}

/// One region's place in its tenant's [`RegionQuota`].
#[derive(Debug)]
pub struct Lease {
    quota: Arc<RegionQuota>,
    tenant: Arc<str>,
}

impl Drop for Lease {
    fn drop(&mut self) {
        let mut held = self.quota.lock();
        if let Some(n) = held.get_mut(&self.tenant) {
            *n = n.saturating_sub(1);
            if *n == 0 {
                held.remove(&self.tenant);
            }
        }
    }
}

/// Arrays of a StepResponse, in field order.
pub const ARRAYS: usize = 10;
/// Bytes before the first array: token, tick, then (offset, length) per array.
pub const HEADER_BYTES: usize = 16 + ARRAYS * 16;

/// The largest size of each of a reply's arrays for `num_worlds` worlds of
/// `obs_size` observations, in field order.
pub fn capacities(num_worlds: usize, obs_size: usize) -> [usize; ARRAYS] {
    let (n, k) = (num_worlds, obs_size);
    [n * k * 8, n * 8, n, n, n * 8, n, n * k * 8, n * 8, n, n * 4]
}

/// The regions of one session's agents, by agent id.
#[derive(Default)]
pub struct SharedResults {
    regions: Mutex<HashMap<String, Held>>,
}

/// A region and its place in its tenant's quota (given back with it).
struct Held {
    region: platform::Region,
    _lease: Lease,
}

impl std::fmt::Debug for SharedResults {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SharedResults").finish_non_exhaustive()
    }
}

impl SharedResults {
    /// A new region for `agent_id` sized by `caps`. An agent that has one
    /// gets it replaced under the same lease (so a tenant at its cap can
    /// still re-share, and a failure leaves the old region in place);
    /// otherwise `lease` is taken first. The caller has checked the agent.
    pub fn share(
        &self,
        agent_id: &str,
        caps: [usize; ARRAYS],
        token: u64,
        lease: impl FnOnce() -> Result<Lease>,
    ) -> Result<pb::ShareStepResultsResponse> {
        let mut regions = self.lock();
        let region = match regions.get_mut(agent_id) {
            Some(held) => {
                held.region = platform::Region::new(caps, token)?;
                &held.region
            }
            None => {
                let lease = lease()?;
                let region = platform::Region::new(caps, token)?;
                let held = regions.entry(agent_id.to_string()).or_insert(Held {
                    region,
                    _lease: lease,
                });
                &held.region
            }
        };
        Ok(pb::ShareStepResultsResponse {
            path: region.path(),
            size: region.len() as u64,
            token,
            doorbell: String::new(),
        })
    }

    /// Drops `agent_id`'s region, if any (its agent left).
    pub fn remove(&self, agent_id: &str) {
        let gone = self.lock().remove(agent_id);
        drop(gone);
    }

    /// Drops every region (the session closed).
    pub fn clear(&self) {
        let gone = std::mem::take(&mut *self.lock());
        drop(gone);
    }

    /// Ok when `agent_id` has a region (FAILED_PRECONDITION otherwise).
    pub fn check(&self, agent_id: &str) -> Result<()> {
        if self.lock().contains_key(agent_id) {
            Ok(())
        } else {
            Err(not_shared())
        }
    }

    /// Whether `agent_id`'s region carries `token` (the doorbell's hello).
    pub fn has_token(&self, agent_id: &str, token: u64) -> bool {
        self.lock()
            .get(agent_id)
            .is_some_and(|h| bool::from(h.region.token().ct_eq(&token)))
    }

    /// Moves `reply`'s arrays into `agent_id`'s region, leaving them empty
    /// and `shared_results` set (FAILED_PRECONDITION without a region).
    pub fn deliver(&self, agent_id: &str, reply: &mut pb::StepResponse) -> Result<()> {
        let mut regions = self.lock();
        let region = &mut regions.get_mut(agent_id).ok_or_else(not_shared)?.region;
        let tick = reply.tick;
        let arrays: [&mut Bytes; ARRAYS] = [
            &mut reply.observations,
            &mut reply.rewards,
            &mut reply.terminated,
            &mut reply.truncated,
            &mut reply.dt_min,
            &mut reply.outcome,
            &mut reply.final_observations,
            &mut reply.final_dt_min,
            &mut reply.reset,
            &mut reply.episode_steps,
        ];
        region.write(tick, arrays.each_ref().map(|b| &b[..]))?;
        for a in arrays {
            *a = Bytes::new();
        }
        reply.shared_results = true;
        Ok(())
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, HashMap<String, Held>> {
        // A panic elsewhere cannot leave a region half-valid for the server:
        // the client checks each step's tick.
        self.regions
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }
}

fn not_shared() -> Error {
    Error::refused(
        Reason::NotShared,
        "shared_results needs a region of this agent's: call ShareStepResults first",
    )
}

#[cfg(target_os = "linux")]
mod platform {
    use std::os::fd::{AsRawFd, OwnedFd};
    use std::sync::atomic::{AtomicUsize, Ordering};

    use rustix::fs::{MemfdFlags, SealFlags};
    use rustix::mm::{MapFlags, ProtFlags};

    use super::{ARRAYS, HEADER_BYTES, MAX_REGIONS};

    /// Regions alive in this process.
    static LIVE: AtomicUsize = AtomicUsize::new(0);
    use crate::error::{Error, Reason, Result};

    /// One sealed, mapped memory file.
    pub struct Region {
        fd: OwnedFd,
        ptr: *mut u8,
        len: usize,
        offsets: [usize; ARRAYS],
        caps: [usize; ARRAYS],
        token: u64,
    }

    // SAFETY: the mapping belongs to this value alone and is only written
    // through `&mut self` (under the regions' mutex).
    unsafe impl Send for Region {}

    fn failed(what: &str, e: rustix::io::Errno) -> Error {
        Error::refused(Reason::Internal, format!("shared memory: {what}: {e}"))
    }

    impl Region {
        pub fn new(caps: [usize; ARRAYS], token: u64) -> Result<Self> {
            if LIVE.fetch_add(1, Ordering::Relaxed) >= MAX_REGIONS {
                LIVE.fetch_sub(1, Ordering::Relaxed);
                return Err(Error::refused(
                    Reason::ServerLimit,
                    format!("{MAX_REGIONS} shared step-results regions are in use: step over the network"),
                ));
            }
            // Counted from here; `Counted` gives the slot back on every early return.
            let slot = Counted;
            let mut offsets = [0; ARRAYS];
            let mut end = HEADER_BYTES;
            for (o, c) in offsets.iter_mut().zip(caps) {
                *o = end;
                end += c.div_ceil(8) * 8;
            }
            let len = end;
            let fd = rustix::fs::memfd_create(
                "uavsim-step-results",
                MemfdFlags::CLOEXEC | MemfdFlags::ALLOW_SEALING,
            )
            .map_err(|e| failed("memfd_create", e))?;
            rustix::fs::ftruncate(&fd, len as u64).map_err(|e| failed("ftruncate", e))?;
            // Sealed at its size: no process can make the server's writes fault.
            rustix::fs::fcntl_add_seals(&fd, SealFlags::SHRINK | SealFlags::GROW)
                .map_err(|e| failed("seal", e))?;
            // SAFETY: a fresh shared mapping of a file of exactly `len` bytes
            // that can no longer change size.
            let ptr = unsafe {
                rustix::mm::mmap(
                    std::ptr::null_mut(),
                    len,
                    ProtFlags::READ | ProtFlags::WRITE,
                    MapFlags::SHARED,
                    &fd,
                    0,
                )
            }
            .map_err(|e| failed("mmap", e))? as *mut u8;
            // Only now, with the server's writable mapping made: from here no
            // write() and no new writable mapping, by anyone (the server
            // needs neither). SEAL last, so nobody can change the seals.
            let sealed =
                rustix::fs::fcntl_add_seals(&fd, SealFlags::FUTURE_WRITE | SealFlags::SEAL);
            if let Err(e) = sealed {
                // SAFETY: the mapping just made, unmapped once.
                let _ = unsafe { rustix::mm::munmap(ptr as *mut _, len) };
                return Err(failed("seal against writes", e));
            }
            std::mem::forget(slot);
            let mut region = Self {
                fd,
                ptr,
                len,
                offsets,
                caps,
                token,
            };
            region.put(0, &token.to_le_bytes());
            Ok(region)
        }

        pub fn path(&self) -> String {
            format!("/proc/{}/fd/{}", std::process::id(), self.fd.as_raw_fd())
        }

        pub fn len(&self) -> usize {
            self.len
        }

        pub fn token(&self) -> u64 {
            self.token
        }

        /// Writes the arrays, their header entries, and the tick last.
        pub fn write(&mut self, tick: u64, arrays: [&[u8]; ARRAYS]) -> Result<()> {
            for (i, a) in arrays.iter().enumerate() {
                if a.len() > self.caps[i] {
                    return Err(Error::refused(
                        Reason::Internal,
                        format!(
                            "shared memory: array {i} of {} bytes over its {}",
                            a.len(),
                            self.caps[i]
                        ),
                    ));
                }
            }
            for (i, a) in arrays.iter().enumerate() {
                self.put(self.offsets[i], a);
                let entry = 16 + 16 * i;
                self.put(entry, &(self.offsets[i] as u64).to_le_bytes());
                self.put(entry + 8, &(a.len() as u64).to_le_bytes());
            }
            self.put(8, &tick.to_le_bytes());
            Ok(())
        }

        fn put(&mut self, at: usize, bytes: &[u8]) {
            assert!(at + bytes.len() <= self.len, "write inside the region");
            // SAFETY: in bounds (checked above) of a live mapping this value owns.
            unsafe { std::ptr::copy_nonoverlapping(bytes.as_ptr(), self.ptr.add(at), bytes.len()) }
        }
    }

    impl Drop for Region {
        fn drop(&mut self) {
            // SAFETY: the mapping made in `new`, unmapped once.
            let _ = unsafe { rustix::mm::munmap(self.ptr as *mut _, self.len) };
            LIVE.fetch_sub(1, Ordering::Relaxed);
        }
    }

    /// A slot of [`LIVE`] taken by a region still being built.
    struct Counted;

    impl Drop for Counted {
        fn drop(&mut self) {
            LIVE.fetch_sub(1, Ordering::Relaxed);
        }
    }
}

#[cfg(not(target_os = "linux"))]
mod platform {
    use super::ARRAYS;
    use crate::error::{Error, Reason, Result};

    /// No region off Linux.
    pub struct Region;

    impl Region {
        pub fn new(_caps: [usize; ARRAYS], _token: u64) -> Result<Self> {
            Err(Error::refused(
                Reason::NoSharedMemory,
                "shared step results need Linux (memfd)",
            ))
        }
        pub fn path(&self) -> String {
            String::new()
        }
        pub fn len(&self) -> usize {
            0
        }
        pub fn token(&self) -> u64 {
            0
        }
        pub fn write(&mut self, _tick: u64, _arrays: [&[u8]; ARRAYS]) -> Result<()> {
            Err(Error::refused(
                Reason::NoSharedMemory,
                "shared step results need Linux (memfd)",
            ))
        }
    }
}
