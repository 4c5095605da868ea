//! Only the server writes a shared step-results region: opened read-write
//! through its `/proc/<pid>/fd/N` path (as any process of the same user can),
//! it refuses write(), a writable shared mapping, mprotect to writable and
//! resizing; honest shared steps still land the network reply's bytes.
#![cfg(target_os = "linux")]

mod common;

use common::region::{arrays, read_region};
use common::*;
use rustix::fs::{Mode, OFlags};
use rustix::io::Errno;
use rustix::mm::{MapFlags, MprotectFlags, ProtFlags};
use uavsim_proto::v1 as pb;

/// Maps `len` bytes of `fd` shared with `prot`.
fn map(
    fd: &std::os::fd::OwnedFd,
    len: usize,
    prot: ProtFlags,
) -> Result<*mut std::ffi::c_void, Errno> {
    // SAFETY: a fresh mapping nobody else uses; unmapped by the caller.
    unsafe { rustix::mm::mmap(std::ptr::null_mut(), len, prot, MapFlags::SHARED, fd, 0) }
}

#[tokio::test]
async fn a_region_refuses_every_writer_but_the_server() {
    let server = start().await;
    let mut c = client(&server).await;
    let (s_net, a_net, _) = ready_session(&mut c, 8, 5).await;
    let (s, a, _) = ready_session(&mut c, 8, 5).await;
    let region = share(&mut c, &s, &a).await;
    let len = region.size as usize;

    // The path opens read-write (nothing forbids the open itself) but
    // nothing can be written through it.
    let rw =
        rustix::fs::open(region.path.as_str(), OFlags::RDWR, Mode::empty()).expect("open O_RDWR");
    assert_eq!(
        rustix::io::write(&rw, b"forged"),
        Err(Errno::PERM),
        "write()"
    );
    assert_eq!(
        rustix::io::pwrite(&rw, &[0xff; 8], 8),
        Err(Errno::PERM),
        "pwrite()"
    );
    assert_eq!(
        map(&rw, len, ProtFlags::READ | ProtFlags::WRITE).err(),
        Some(Errno::PERM),
        "mmap(PROT_WRITE, MAP_SHARED)"
    );
    assert!(rustix::fs::ftruncate(&rw, 0).is_err(), "shrinking");
    assert!(
        rustix::fs::ftruncate(&rw, len as u64 * 2).is_err(),
        "growing"
    );
    // A read-only shared mapping cannot be made writable later, whichever
    // way the file was opened.
    let ro = rustix::fs::open(region.path.as_str(), OFlags::RDONLY, Mode::empty()).unwrap();
    for fd in [&rw, &ro] {
        let p = map(fd, len, ProtFlags::READ).expect("a read-only mapping");
        // SAFETY: the mapping just made, of `len` bytes.
        let up =
            unsafe { rustix::mm::mprotect(p, len, MprotectFlags::READ | MprotectFlags::WRITE) };
        assert_eq!(up, Err(Errno::ACCESS), "mprotect(PROT_WRITE)");
        // SAFETY: as above, unmapped once.
        unsafe { rustix::mm::munmap(p, len).unwrap() };
    }
    drop((rw, ro));

    // The server's own writes still land: the same bytes as the network.
    for k in 0..20 {
        let acts = pack(&[if k % 2 == 0 { 0.9 } else { 0.3 }; 16]);
        let net = step(&mut c, &s_net, &a_net, acts.clone()).await.unwrap();
        let shm = c
            .step(pb::StepRequest {
                session_id: s.clone(),
                agent_id: a.clone(),
                actions: acts,
                shared_results: true,
            })
            .await
            .unwrap()
            .into_inner();
        assert_eq!(shm.tick, net.tick);
        assert_eq!(
            read_region(&region.path, region.token, shm.tick),
            arrays(&net),
            "step {k}"
        );
    }
    server.shutdown().await;
}
