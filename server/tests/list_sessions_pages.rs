//! ListSessions answers in pages (100 by default, at most 1000) in id
//! order, and following next_page_token visits every session exactly once.

mod common;

use common::*;
use tonic::Code;
use uavsim_proto::v1 as pb;

#[tokio::test]
async fn pages_cover_every_session_once() {
    let server = start().await;
    let mut c = client(&server).await;
    let mut made: Vec<String> = Vec::new();
    for i in 0..250 {
        made.push(create(&mut c, create_req(pb::Scenario::FlyToPoint, 1, i)).await);
    }
    made.sort();
    let mut seen = Vec::new();
    let mut token = String::new();
    let mut pages = Vec::new();
    loop {
        let page = c
            .list_sessions(pb::ListSessionsRequest {
                page_size: 0,
                page_token: token.clone(),
            })
            .await
            .unwrap()
            .into_inner();
        pages.push(page.sessions.len());
        seen.extend(page.sessions.into_iter().map(|s| s.session_id));
        if page.next_page_token.is_empty() {
            break;
        }
        token = page.next_page_token;
    }
    assert_eq!(pages, vec![100, 100, 50]);
    assert_eq!(seen, made, "every session once, in id order");
    let big = c
        .list_sessions(pb::ListSessionsRequest {
            page_size: 1000,
            page_token: String::new(),
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(big.sessions.len(), 250);
    assert!(big.next_page_token.is_empty());
    assert_status(
        c.list_sessions(pb::ListSessionsRequest {
            page_size: 1001,
            page_token: String::new(),
        })
        .await,
        Code::InvalidArgument,
        "page_size",
    );
    server.shutdown().await;
}
