//! Closing needs the session's owner token: the creating client closes by
//! bare id; another client is PERMISSION_DENIED with the bare id, with the
//! join ticket or with the join secret as the token, and succeeds with the
//! owner token handed to it.

mod common;

use common::TestServer;
use uavsim_client::{Client, Code, Role, Scenario, SessionConfig};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn only_the_owner_token_closes() {
    let srv = TestServer::start().await;
    let owner = Client::connect(&srv.addr).await.unwrap();
    let cfg = || {
        SessionConfig::new(Scenario::Intercept)
            .num_worlds(1)
            .seed(5)
    };
    let session = owner.create_session(cfg()).await.unwrap();
    let id = session.id().to_string();
    let ticket = session.join_ticket().unwrap();
    let secret = session.join_secret().unwrap().to_string();

    let other = Client::connect(&srv.addr).await.unwrap();
    for e in [
        other.close_session(&id).await.unwrap_err(),
        other.close_session(&ticket).await.unwrap_err(),
        other
            .close_session_with_token(&id, &secret)
            .await
            .unwrap_err(),
        other
            .open_session(&ticket)
            .await
            .unwrap()
            .close()
            .await
            .unwrap_err(),
    ] {
        assert_eq!(e.code(), Code::PermissionDenied, "{e}");
    }
    // Having joined with the ticket gives no right to close either.
    let agent = other.join(&ticket, Role::Interceptor).await.unwrap();
    let e = other.close_session(&id).await.unwrap_err();
    assert_eq!(e.code(), Code::PermissionDenied, "{e}");
    agent.leave().await.unwrap();
    assert_eq!(owner.get_session(&id).await.unwrap().session_id, id);

    // The owner token works from any client.
    let token = session.owner_token().unwrap().to_string();
    other.close_session_with_token(&id, &token).await.unwrap();
    let e = owner.get_session(&id).await.unwrap_err();
    assert_eq!(e.code(), Code::NotFound, "{e}");

    // The creator closes by bare id, through a clone of its client too.
    let second = owner.create_session(cfg()).await.unwrap();
    owner.clone().close_session(second.id()).await.unwrap();
    let e = owner.get_session(second.id()).await.unwrap_err();
    assert_eq!(e.code(), Code::NotFound, "{e}");
    srv.stop().await;
}
