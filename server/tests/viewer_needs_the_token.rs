//! The web viewer honours the server's tokens: without one, or with a wrong
//! one, it answers 401 and no session data; a tenant's token (as a header
//! or as `?token=`) sees that tenant's sessions only, the admin's sees all.

mod common;

use common::http::{get, Events};
use common::*;
use uavsim_proto::v1 as pb;
use uavsim_server::{BearerToken, TenantToken};

fn listed(body: &str) -> Vec<String> {
    let v: serde_json::Value = serde_json::from_str(body).expect("JSON");
    v.as_array()
        .unwrap()
        .iter()
        .map(|r| r["id"].as_str().unwrap().to_string())
        .collect()
}

#[tokio::test]
async fn tokens_and_tenants() {
    let mut cfg = config();
    cfg.viewer_listen = Some("127.0.0.1:0".parse().unwrap());
    cfg.tenants = vec![
        TenantToken::parse_line("alice tok-alice").unwrap(),
        TenantToken::parse_line("bob tok-bob").unwrap(),
    ];
    cfg.admin_token = Some(BearerToken::new("tok-admin").unwrap());
    let server = start_with(cfg).await;
    let v = server.viewer_addr().unwrap();
    let a = as_token(&server, "tok-alice")
        .await
        .create_session(create_req(pb::Scenario::FlyToPoint, 2, 1))
        .await
        .unwrap()
        .into_inner()
        .session_id;
    let b = as_token(&server, "tok-bob")
        .await
        .create_session(create_req(pb::Scenario::FlyToPoint, 2, 2))
        .await
        .unwrap()
        .into_inner()
        .session_id;

    // The page itself holds no data, so it is served to anyone.
    assert_eq!(get(v, "/", &[]).await.status, 200);
    for (path, headers) in [
        ("/api/sessions".to_string(), vec![]),
        ("/api/sessions?token=wrong".to_string(), vec![]),
        (
            "/api/sessions".to_string(),
            vec!["Authorization: Bearer wrong"],
        ),
        (
            "/api/sessions".to_string(),
            vec!["Authorization: Basic tok-alice"],
        ),
        (format!("/api/sessions/{a}/frames"), vec![]),
        (format!("/api/sessions/{a}/frames?token=tok-alicex"), vec![]),
    ] {
        let r = get(v, &path, &headers).await;
        assert_eq!(r.status, 401, "{path} {headers:?}: {}", r.body);
        assert!(!r.body.contains(&a) && !r.body.contains(&b), "{}", r.body);
        assert!(!r.body.contains("worlds"), "no data: {}", r.body);
    }

    let alice = get(v, "/api/sessions?token=tok-alice", &[]).await;
    assert_eq!((alice.status, listed(&alice.body)), (200, vec![a.clone()]));
    let bob = get(v, "/api/sessions", &["Authorization: Bearer tok-bob"]).await;
    assert_eq!((bob.status, listed(&bob.body)), (200, vec![b.clone()]));
    let admin = get(v, "/api/sessions?token=tok-admin", &[]).await;
    let mut all = listed(&admin.body);
    all.sort();
    let mut want = vec![a.clone(), b.clone()];
    want.sort();
    assert_eq!(all, want);

    // Another tenant's session is as missing as an unknown one.
    let r = get(v, &format!("/api/sessions/{a}/frames?token=tok-bob"), &[]).await;
    assert_eq!(r.status, 404);
    let r = get(v, "/api/sessions/s-nope/frames?token=tok-admin", &[]).await;
    assert_eq!(r.status, 404);
    let feed = Events::open(v, &format!("/api/sessions/{a}/frames?token=tok-alice")).await;
    assert_eq!(feed.status, 200);
    let feed = Events::open(v, &format!("/api/sessions/{b}/frames?token=tok-admin")).await;
    assert_eq!(feed.status, 200);
    server.shutdown().await;
}
