//! A single-agent step gives the same reply and the same error (code and
//! message) whether it takes the inline fast path (`Session::step_single`)
//! or the general tick barrier (`Session::submit`), each behind the edge's
//! action check as the service drives them.

use std::sync::Arc;
use std::time::Duration;

use uavsim::{Batch, BatchOptions, Role, Scenario, SimConfig, ACTION_SIZE};
use uavsim_proto::v1 as pb;
use uavsim_server::edge::Actions;
use uavsim_server::session::{Session, SessionOptions, TickKind};
use uavsim_server::Error;

const N: usize = 3;

fn session(inline_max_cost: u64) -> Arc<Session> {
    let batch = Batch::new(
        SimConfig::default(),
        BatchOptions::new(Scenario::Evade, N, 5),
    )
    .unwrap();
    Arc::new(Session::new(
        batch,
        String::new(),
        SessionOptions {
            barrier_deadline: Duration::from_secs(5),
            inline_max_cost,
        },
    ))
}

fn le(values: &[f64]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

/// The fast path as the service drives it: check at the edge, then step
/// (`None`: the session wants the general path).
fn via_fast(s: &Session, agent: &str, bytes: &[u8]) -> Option<Result<pb::StepResponse, Error>> {
    let actions = match Actions::checked(bytes, N, ACTION_SIZE) {
        Ok(a) => a,
        Err(e) => return Some(Err(e)),
    };
    s.step_single(agent, actions)
        .map(|r| r.and_then(|reply| reply.into_step()))
}

/// The general path as the service drives it: check and decode at the
/// edge, then submit.
async fn via_barrier(
    s: &Arc<Session>,
    agent: &str,
    bytes: &[u8],
) -> Result<pb::StepResponse, Error> {
    let actions = Actions::checked(bytes, N, ACTION_SIZE)?.to_vec();
    s.submit(agent, TickKind::Step, actions).await?.into_step()
}

fn outcome(r: Result<pb::StepResponse, Error>) -> Result<pb::StepResponse, (tonic::Code, String)> {
    r.map_err(|e| (e.code(), e.to_string()))
}

#[tokio::test]
async fn same_replies_and_same_errors_on_both_paths() {
    let fast = session(64);
    let slow = session(0);
    let (fa, _l1) = fast
        .join(Role::Evader, fast.ownership().owner_token())
        .unwrap();
    let (sa, _l2) = slow
        .join(Role::Evader, slow.ownership().owner_token())
        .unwrap();
    assert!(via_fast(&fast, &fa, &le(&[0.5; N * ACTION_SIZE])).is_some());
    assert!(via_fast(&slow, &sa, &le(&[0.5; N * ACTION_SIZE])).is_none());

    let good = le(&[0.6; N * ACTION_SIZE]);
    let mut nan = [0.6; N * ACTION_SIZE];
    nan[3] = f64::NAN;
    let mut high = [0.6; N * ACTION_SIZE];
    high[4] = 1.5;
    // Before the first reset, then bad actions, then unknown agents.
    let cases: Vec<(&str, Vec<u8>, bool)> = vec![
        ("not reset yet", good.clone(), true),
        ("short", good[..good.len() - 8].to_vec(), true),
        ("empty", Vec::new(), true),
        ("NaN", le(&nan), true),
        ("above 1", le(&high), true),
        ("unknown agent", good.clone(), false),
    ];
    let mut checked = 0;
    for reset_first in [false, true] {
        if reset_first {
            for (s, a) in [(&fast, &fa), (&slow, &sa)] {
                let reset = TickKind::Reset {
                    mask: None,
                    seed: None,
                };
                s.submit(a, reset, Vec::new()).await.unwrap();
            }
        }
        for (name, bytes, own_agent) in &cases {
            let (fa, sa) = if *own_agent {
                (fa.as_str(), sa.as_str())
            } else {
                ("a-nobody", "a-nobody")
            };
            let f = outcome(via_fast(&fast, fa, bytes).unwrap());
            let s = outcome(via_barrier(&slow, sa, bytes).await);
            match (&f, &s) {
                (Err((fc, fm)), Err((sc, sm))) => {
                    assert_eq!(fc, sc, "{name}: codes differ");
                    // Messages name the session id, which differs.
                    let strip = |m: &str| m.replace(fast.id(), "S").replace(slow.id(), "S");
                    assert_eq!(strip(fm), strip(sm), "{name}: messages differ");
                    checked += 1;
                }
                (Ok(_), Ok(_)) => {}
                _ => panic!("{name} (reset first: {reset_first}): fast {f:?} vs barrier {s:?}"),
            }
        }
    }
    assert!(checked >= 8, "the table must exercise errors on both paths");

    // Good steps: identical replies (the two sessions share seed and actions).
    for k in 0..200 {
        let a = le(&[if (k / 9) % 2 == 0 { 0.3 } else { 0.9 }; N * ACTION_SIZE]);
        let f = via_fast(&fast, &fa, &a).unwrap().unwrap();
        let s = via_barrier(&slow, &sa, &a).await.unwrap();
        assert_eq!(f, s, "step {k}");
    }

    // A closed session answers alike.
    fast.close("closed by the test");
    slow.close("closed by the test");
    let f = outcome(via_fast(&fast, &fa, &good).unwrap()).unwrap_err();
    let s = outcome(via_barrier(&slow, &sa, &good).await).unwrap_err();
    assert_eq!(f.0, s.0);
    assert_eq!(f.0, tonic::Code::NotFound);
}
