//! A shared step-results region read as a client reads it, and a reply's
//! arrays in the region's order.

use uavsim_proto::v1 as pb;

/// The region's arrays after the step that completed `tick`, in field
/// order, checking its token and tick.
pub fn read_region(path: &str, token: u64, tick: u64) -> Vec<Vec<u8>> {
    let bytes = std::fs::read(path).expect("the region opens through /proc");
    let u64_at = |i: usize| u64::from_le_bytes(bytes[i..i + 8].try_into().unwrap());
    assert_eq!(u64_at(0), token, "token");
    assert_eq!(u64_at(8), tick, "tick written last");
    (0..10)
        .map(|k| {
            let (off, len) = (u64_at(16 + 16 * k) as usize, u64_at(24 + 16 * k) as usize);
            bytes[off..off + len].to_vec()
        })
        .collect()
}

/// `r`'s ten arrays in the region's order.
pub fn arrays(r: &pb::StepResponse) -> Vec<Vec<u8>> {
    [
        &r.observations,
        &r.rewards,
        &r.terminated,
        &r.truncated,
        &r.dt_min,
        &r.outcome,
        &r.final_observations,
        &r.final_dt_min,
        &r.reset,
        &r.episode_steps,
    ]
    .iter()
    .map(|b| b.to_vec())
    .collect()
}
