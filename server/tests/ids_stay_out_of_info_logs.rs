//! INFO logs never carry an agent id or a secret (owner token, join secret,
//! bearer token): whoever reads the log must not be able to act as an agent.
//! Role and session id are logged, so the capture is known to work.

mod common;

use std::io::Write;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use common::*;
use tracing_subscriber::filter::LevelFilter;
use uavsim_proto::v1 as pb;
use uavsim_server::TenantToken;

/// Everything the subscriber writes.
#[derive(Clone, Default)]
struct Captured(Arc<Mutex<Vec<u8>>>);

impl Write for Captured {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.lock().unwrap().extend_from_slice(buf);
        Ok(buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

#[tokio::test]
async fn info_logs_hold_no_agent_id_and_no_secret() {
    let log = Captured::default();
    let writer = log.clone();
    let subscriber = tracing_subscriber::fmt()
        .with_max_level(LevelFilter::INFO)
        .with_ansi(false)
        .with_writer(move || writer.clone())
        .finish();
    tracing::subscriber::set_global_default(subscriber).expect("the only subscriber");

    let mut cfg = config();
    cfg.tenants = vec![TenantToken::parse_line("alice tok-alice-0123456789").unwrap()];
    let server = start_with(cfg).await;
    let mut c = as_token(&server, "tok-alice-0123456789").await;
    let created = c
        .create_session(create_req(pb::Scenario::Intercept, 2, 3))
        .await
        .unwrap()
        .into_inner();
    let s = created.session_id.clone();
    let join = |role: pb::Role, credential: &str| pb::JoinSessionRequest {
        session_id: s.clone(),
        role: role as i32,
        credential: credential.into(),
    };
    let e = c
        .join_session(join(pb::Role::Evader, &created.owner_token))
        .await
        .unwrap()
        .into_inner()
        .agent_id;
    // The interceptor joins on its own connection and drops it: a disconnect.
    let mut other = as_token(&server, "tok-alice-0123456789").await;
    let i = other
        .join_session(join(pb::Role::Interceptor, &created.join_secret))
        .await
        .unwrap()
        .into_inner()
        .agent_id;
    drop(other);
    let t0 = std::time::Instant::now();
    while server.registry().get(&s).unwrap().check_agent(&i).is_ok() {
        assert!(
            t0.elapsed() < Duration::from_secs(5),
            "the disconnect is seen"
        );
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    c.share_step_results(pb::ShareStepResultsRequest {
        session_id: s.clone(),
        agent_id: e.clone(),
    })
    .await
    .unwrap();
    c.leave_session(pb::LeaveSessionRequest {
        session_id: s.clone(),
        agent_id: e.clone(),
    })
    .await
    .unwrap();
    c.close_session(pb::CloseSessionRequest {
        session_id: s.clone(),
        owner_token: created.owner_token.clone(),
    })
    .await
    .unwrap();
    server.shutdown().await;

    let text = String::from_utf8(log.0.lock().unwrap().clone()).unwrap();
    assert!(
        text.contains("agent joined") && text.contains("agent left"),
        "{text}"
    );
    assert!(text.contains("disconnected") && text.contains(&s), "{text}");
    for (what, secret) in [
        ("evader id", e.as_str()),
        ("interceptor id", i.as_str()),
        ("owner token", created.owner_token.as_str()),
        ("join secret", created.join_secret.as_str()),
        ("bearer token", "tok-alice-0123456789"),
    ] {
        assert!(
            !text.contains(secret),
            "the {what} is in the INFO log:\n{text}"
        );
    }
}
