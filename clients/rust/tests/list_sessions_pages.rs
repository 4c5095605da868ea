//! `list_sessions` follows ListSessions pages: 250 sessions come back whole
//! over the default pages of 100 (100, 100, 50) and over other page sizes;
//! a page size above 1000 is INVALID_ARGUMENT.

mod common;

use std::collections::HashSet;

use common::TestServer;
use uavsim_client::{Client, Code, Scenario, SessionConfig};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_hundred_fifty_sessions_over_pages() {
    let srv = TestServer::start().await;
    let client = Client::connect(&srv.addr).await.unwrap();
    let mut made = Vec::new();
    for i in 0..250u64 {
        let s = client
            .create_session(
                SessionConfig::new(Scenario::FlyToPoint)
                    .num_worlds(1)
                    .seed(i),
            )
            .await
            .unwrap();
        made.push(s);
    }
    let ids: HashSet<String> = made.iter().map(|s| s.id().to_string()).collect();
    assert_eq!(ids.len(), 250);

    let listed = client.list_sessions().await.unwrap();
    assert_eq!(listed.len(), 250);
    assert_eq!(
        listed
            .iter()
            .map(|s| s.session_id.clone())
            .collect::<HashSet<_>>(),
        ids
    );

    let mut sizes = Vec::new();
    let mut token = String::new();
    loop {
        let page = client.list_sessions_page(0, &token).await.unwrap();
        sizes.push(page.sessions.len());
        if page.next_page_token.is_empty() {
            break;
        }
        token = page.next_page_token;
    }
    assert_eq!(sizes, [100, 100, 50]);

    for size in [7, 1000] {
        let got = client.list_sessions_with_page_size(size).await.unwrap();
        assert_eq!(got.len(), 250, "page size {size}");
        assert_eq!(
            got.into_iter()
                .map(|s| s.session_id)
                .collect::<HashSet<_>>(),
            ids
        );
    }
    let e = client.list_sessions_with_page_size(1001).await.unwrap_err();
    assert_eq!(e.code(), Code::InvalidArgument, "{e}");

    for s in made.drain(..150) {
        s.close().await.unwrap();
    }
    let left: HashSet<String> = made.iter().map(|s| s.id().to_string()).collect();
    let listed = client.list_sessions().await.unwrap();
    assert_eq!(
        listed
            .into_iter()
            .map(|s| s.session_id)
            .collect::<HashSet<_>>(),
        left
    );
    srv.stop().await;
}
