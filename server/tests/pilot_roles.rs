//! A scenario role left out of `agent_roles` is flown by the sim's pilot:
//! the lone agent's ticks complete at once, and the spec says who flies what.

mod common;

use std::time::{Duration, Instant};

use common::*;
use uavsim::{Batch, BatchOptions, Role, Scenario, SimConfig};
use uavsim_proto::v1 as pb;

#[tokio::test]
async fn pilot_flies_the_roles_no_agent_takes() {
    let server = start().await;
    let mut c = client(&server).await;
    let mut req = create_req(pb::Scenario::Intercept, 2, 21);
    req.agent_roles = vec![pb::Role::Evader as i32];
    let created = c.create_session(req).await.unwrap().into_inner();
    remember(&created);
    let spec = created.spec.unwrap();
    assert_eq!(spec.roles.len(), 2);
    assert!(spec.roles[0].agent_controlled);
    assert!(!spec.roles[1].agent_controlled);
    let s = created.session_id;
    let a = join(&mut c, &s, pb::Role::Evader).await;

    let mut opts = BatchOptions::new(Scenario::Intercept, 2, 21);
    opts.agent_roles = vec![Role::Evader];
    let mut local = Batch::new(SimConfig::default(), opts).unwrap();
    local.reset(None, None).unwrap();
    let t0 = Instant::now();
    reset(&mut c, &s, &a).await.unwrap();
    let act = vec![0.6; 4];
    for _ in 0..20 {
        let r = step(&mut c, &s, &a, pack(&act)).await.unwrap();
        local.step(&[&act]).unwrap();
        assert_eq!(unpack(&r.observations), local.observations(Role::Evader));
    }
    assert!(t0.elapsed() < Duration::from_secs(1), "no barrier wait");
    server.shutdown().await;
}
