//! Stable-Rust fallback of the cargo-fuzz targets in `fuzz/`: random and
//! structured inputs through `uavsim_server::harness` (decoding every
//! request type, edge validation, the tick barrier and stepping through the
//! real service). Invariants: no panic, no INTERNAL/UNKNOWN status.
//! `UAVSIM_FUZZ_CASES` scales the case count (default 300 per strategy).

use proptest::prelude::*;
use prost::Message;
use uavsim_proto::v1 as pb;
use uavsim_server::harness;

fn cases() -> u32 {
    std::env::var("UAVSIM_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(300)
}

/// f64 values biased to the interesting ones.
fn value() -> impl Strategy<Value = f64> {
    prop_oneof![
        3 => 0.0..=1.0f64,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => Just(-0.0),
        1 => any::<f64>(),
        1 => any::<u64>().prop_map(f64::from_bits),
    ]
}

fn create() -> impl Strategy<Value = pb::CreateSessionRequest> {
    (
        prop_oneof![4 => 1..=3i32, 1 => any::<i32>()],
        prop_oneof![4 => 1..=4u32, 1 => Just(0u32), 1 => any::<u32>()],
        (
            any::<u64>(),
            prop_oneof![4 => Just(0u64), 1 => any::<u64>(), 1 => Just(u64::MAX)],
        ),
        prop_oneof![4 => 0..=3i32, 1 => any::<i32>()],
        prop_oneof![4 => 0..=2i32, 1 => any::<i32>()],
        prop::collection::vec(prop_oneof![4 => 1..=2i32, 1 => any::<i32>()], 0..3),
        prop::collection::hash_map(
            prop_oneof![
                Just("dt_min.v_max".to_string()),
                Just("control_period".to_string()),
                ".{0,12}"
            ],
            prop_oneof![Just("30".to_string()), Just("NaN".to_string()), ".{0,8}"],
            0..2,
        ),
    )
        .prop_map(
            |(scenario, n, (seed, first), autoreset, scaling, roles, settings)| {
                pb::CreateSessionRequest {
                    scenario,
                    num_worlds: n,
                    seed,
                    first_world_index: first,
                    action_repeat: 0,
                    // 0, 2 and 3 are valid, 1 and 4 are not.
                    dimensions: (seed % 5) as u32,
                    settings,
                    autoreset,
                    observation_scaling: scaling,
                    agent_roles: roles,
                    label: String::new(),
                }
            },
        )
}

fn request() -> impl Strategy<Value = pb::StreamRequest> {
    let ids = prop_oneof![8 => Just(3u64), 1 => Just(0u64), 1 => Just(1u64), 1 => Just(2u64)];
    let step = (prop::collection::vec(value(), 0..12), any::<u8>()).prop_map(|(v, cut)| {
        let mut b: Vec<u8> = v.iter().flat_map(|x| x.to_le_bytes()).collect();
        if cut % 7 == 0 && !b.is_empty() {
            b.pop(); // a length that is not a multiple of 8
        }
        pb::stream_request::Kind::Step(pb::StepRequest {
            session_id: "x".into(),
            agent_id: "y".into(),
            actions: b.into(),
            shared_results: false,
        })
    });
    let reset = (
        prop::collection::vec(prop_oneof![4 => 0..=1u8, 1 => any::<u8>()], 0..5),
        prop::option::of(any::<u64>()),
    )
        .prop_map(|(mask, seed)| {
            pb::stream_request::Kind::Reset(pb::ResetRequest {
                session_id: String::new(),
                agent_id: String::new(),
                mask: mask.into(),
                seed,
            })
        });
    (
        ids,
        prop::option::weighted(0.95, prop_oneof![4 => step, 1 => reset]),
    )
        .prop_map(|(request_id, kind)| pb::StreamRequest { request_id, kind })
}

fn encode(c: &pb::CreateSessionRequest, reqs: &[pb::StreamRequest]) -> Vec<u8> {
    let head = c.encode_to_vec();
    let mut out = vec![head.len().min(255) as u8];
    out.extend_from_slice(&head[..head.len().min(255)]);
    for r in reqs {
        r.encode_length_delimited(&mut out).unwrap();
    }
    out
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(), failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn random_bytes(data in prop::collection::vec(any::<u8>(), 0..512)) {
        harness::run(&data);
    }

    #[test]
    fn structured_sessions(c in create(), reqs in prop::collection::vec(request(), 0..24)) {
        harness::run(&encode(&c, &reqs));
    }

    #[test]
    fn mutated_sessions(
        c in create(),
        reqs in prop::collection::vec(request(), 1..12),
        flips in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..6),
    ) {
        let mut data = encode(&c, &reqs);
        for (i, b) in flips {
            let i = i.index(data.len());
            data[i] ^= b;
        }
        harness::run(&data);
    }
}
