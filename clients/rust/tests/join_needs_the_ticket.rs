//! Joining needs the session's owner token or join secret: the creating
//! client joins by bare id, another client only with the join ticket
//! (`"<session_id>:<join_secret>"`); a bare id or a wrong secret is
//! PERMISSION_DENIED.

mod common;

use common::TestServer;
use uavsim_client::{parse_join_ticket, Client, Code, Role, Scenario, SessionConfig};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn another_client_joins_only_with_the_ticket() {
    let srv = TestServer::start().await;
    let owner = Client::connect(&srv.addr).await.unwrap();
    let session = owner
        .create_session(
            SessionConfig::new(Scenario::Intercept)
                .num_worlds(1)
                .seed(4),
        )
        .await
        .unwrap();
    let id = session.id().to_string();
    let (owner_token, secret) = (
        session.owner_token().expect("an owner token").to_string(),
        session.join_secret().expect("a join secret").to_string(),
    );
    assert!(!owner_token.is_empty() && !secret.is_empty() && owner_token != secret);
    assert!(!id.contains(':'));
    let ticket = session.join_ticket().unwrap();
    assert_eq!(ticket, format!("{id}:{secret}"));
    assert_eq!(
        parse_join_ticket(&ticket).unwrap(),
        (id.as_str(), Some(secret.as_str()))
    );
    assert_eq!(owner.join_ticket(&id).as_deref(), Some(ticket.as_str()));
    assert_eq!(
        owner.owner_token(&id).as_deref(),
        Some(owner_token.as_str())
    );
    // No secret in the handle's Debug output.
    let shown = format!("{session:?}");
    assert!(
        !shown.contains(&secret) && !shown.contains(&owner_token),
        "{shown}"
    );

    let other = Client::connect(&srv.addr).await.unwrap();
    // A bare id: the handle opens (the id names the session), joining is refused.
    let e = other.join(&id, Role::Interceptor).await.unwrap_err();
    assert_eq!(e.code(), Code::PermissionDenied, "{e}");
    let e = other
        .join(format!("{id}:not-the-secret"), Role::Interceptor)
        .await
        .unwrap_err();
    assert_eq!(e.code(), Code::PermissionDenied, "{e}");
    assert!(other.join_ticket(&id).is_none());
    assert!(session.info().await.unwrap().joined_roles.is_empty());

    let interceptor = other.join(&ticket, Role::Interceptor).await.unwrap();
    assert_eq!(interceptor.session_id(), id);
    // Having joined with it, the other client may hand the ticket on.
    assert_eq!(other.join_ticket(&id).as_deref(), Some(ticket.as_str()));
    // The creator joins by bare id.
    let evader = owner.join(&id, Role::Evader).await.unwrap();
    let (a, b) = tokio::join!(
        evader.reset(None, Some(2)),
        interceptor.reset(None, Some(2))
    );
    assert_eq!(a.unwrap().tick, b.unwrap().tick);
    let (a, b) = tokio::join!(evader.step(&[0.6, 0.6]), interceptor.step(&[0.6, 0.6]));
    assert_eq!(a.unwrap().tick, b.unwrap().tick);
    interceptor.leave().await.unwrap();
    evader.leave().await.unwrap();
    session.close().await.unwrap();
    srv.stop().await;
}
