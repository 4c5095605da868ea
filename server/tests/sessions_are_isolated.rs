//! Sessions belong to their creator: joining needs the owner token or the
//! join secret (without it another tenant's JoinSession gets NOT_FOUND, as
//! for no session), closing needs the owner token, each tenant lists only its
//! own sessions (an admin lists and closes all), and tenant quotas hold.

mod common;

use common::*;
use tonic::Code;
use uavsim_proto::v1 as pb;
use uavsim_server::{BearerToken, TenantToken};

fn join_req(s: &str, role: pb::Role, credential: &str) -> pb::JoinSessionRequest {
    pb::JoinSessionRequest {
        session_id: s.into(),
        role: role as i32,
        credential: credential.into(),
    }
}

fn ids(r: pb::ListSessionsResponse) -> Vec<String> {
    r.sessions.into_iter().map(|s| s.session_id).collect()
}

#[tokio::test]
async fn credentials_tenants_admin_and_quotas() {
    let mut cfg = config();
    cfg.tenants = vec![
        TenantToken::parse_line("alice tok-alice max_sessions=2 max_worlds=10").unwrap(),
        TenantToken::parse_line("bob tok-bob").unwrap(),
    ];
    cfg.admin_token = Some(BearerToken::new("tok-admin").unwrap());
    let server = start_with(cfg).await;
    let mut alice = as_token(&server, "tok-alice").await;
    let mut bob = as_token(&server, "tok-bob").await;
    let mut admin = as_token(&server, "tok-admin").await;

    let created = alice
        .create_session(create_req(pb::Scenario::Intercept, 2, 1))
        .await
        .unwrap()
        .into_inner();
    let s = created.session_id.clone();
    assert!(created.owner_token.len() >= 32 && created.join_secret.len() >= 32);
    assert_ne!(created.owner_token, created.join_secret);

    // Bob sees nothing of Alice's, and cannot take a role (to JoinSession it
    // does not exist) or close it by id.
    assert!(ids(bob.list_sessions(list_req()).await.unwrap().into_inner()).is_empty());
    assert_eq!(
        ids(alice.list_sessions(list_req()).await.unwrap().into_inner()),
        vec![s.clone()]
    );
    for cred in ["", "guess", &created.join_secret[..20]] {
        assert_status(
            bob.join_session(join_req(&s, pb::Role::Evader, cred)).await,
            Code::NotFound,
            "no session",
        );
    }
    for token in ["", created.join_secret.as_str()] {
        assert_status(
            bob.close_session(pb::CloseSessionRequest {
                session_id: s.clone(),
                owner_token: token.into(),
            })
            .await,
            Code::PermissionDenied,
            "owner_token",
        );
    }
    // Alice herself, with a wrong credential, is told why.
    assert_status(
        alice
            .join_session(join_req(&s, pb::Role::Evader, "guess"))
            .await,
        Code::PermissionDenied,
        "credential",
    );
    // With the join secret Alice handed over, Bob plays her interceptor;
    // the owner token joins too. Nothing was taken by the refusals.
    alice
        .join_session(join_req(&s, pb::Role::Evader, &created.owner_token))
        .await
        .unwrap();
    bob.join_session(join_req(&s, pb::Role::Interceptor, &created.join_secret))
        .await
        .unwrap();

    // Quotas: two sessions, ten worlds.
    assert_status(
        alice
            .create_session(create_req(pb::Scenario::FlyToPoint, 9, 2))
            .await,
        Code::ResourceExhausted,
        "quota of 10 worlds",
    );
    let second = alice
        .create_session(create_req(pb::Scenario::FlyToPoint, 8, 2))
        .await
        .unwrap()
        .into_inner();
    assert_status(
        alice
            .create_session(create_req(pb::Scenario::FlyToPoint, 1, 3))
            .await,
        Code::ResourceExhausted,
        "quota of 2 sessions",
    );
    // Bob has no quota of his own.
    let bobs = bob
        .create_session(create_req(pb::Scenario::FlyToPoint, 30, 4))
        .await
        .unwrap()
        .into_inner();

    // The admin lists everyone's and closes any; the owner closes its own.
    let mut all = ids(admin.list_sessions(list_req()).await.unwrap().into_inner());
    all.sort();
    let mut want = vec![
        s.clone(),
        second.session_id.clone(),
        bobs.session_id.clone(),
    ];
    want.sort();
    assert_eq!(all, want);
    admin
        .close_session(pb::CloseSessionRequest {
            session_id: bobs.session_id.clone(),
            owner_token: String::new(),
        })
        .await
        .unwrap();
    alice
        .close_session(pb::CloseSessionRequest {
            session_id: second.session_id.clone(),
            owner_token: second.owner_token.clone(),
        })
        .await
        .unwrap();
    // A freed quota slot can be used again.
    alice
        .create_session(create_req(pb::Scenario::FlyToPoint, 1, 5))
        .await
        .unwrap();
    server.shutdown().await;
}
