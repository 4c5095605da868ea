//! Replies a client does not read are bounded: per connection and over the
//! server by their byte budgets (beyond: RESOURCE_EXHAUSTED, nothing done),
//! StepStream replies included, and a connection whose ready replies stay
//! unread past the reader timeout is closed, its memory returned.

mod common;

use std::time::{Duration, Instant};

use common::hostile::{frame, ZeroWindow};
use common::*;
use prost::Message;
use uavsim_proto::v1 as pb;

const PER_CONN: usize = 1 << 20;
const TOTAL: usize = 2 << 20;
const LIST: &str = "/uavsim.v1.Simulator/ListSessions";
const EXHAUSTED: i32 = tonic::Code::ResourceExhausted as i32;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn unread_replies_stay_within_the_budgets_and_time_out() {
    let mut cfg = config();
    cfg.reply_budget_per_connection = PER_CONN;
    cfg.reply_budget_total = TOTAL;
    cfg.reader_timeout = Duration::from_millis(1500);
    let server = start_with(cfg).await;
    let mut honest = client(&server).await;
    // 300 sessions make a first page of about 0.75 MB.
    for i in 0..300 {
        create(&mut honest, create_req(pb::Scenario::FlyToPoint, 1, i)).await;
    }
    let page = frame(&pb::ListSessionsRequest {
        page_size: 1000,
        page_token: String::new(),
    });
    let size = honest
        .list_sessions(pb::ListSessionsRequest {
            page_size: 1000,
            page_token: String::new(),
        })
        .await
        .unwrap()
        .into_inner()
        .encoded_len();
    assert!(
        size > PER_CONN / 2 && size < PER_CONN,
        "a page of {size} bytes"
    );

    // One connection: its first page waits for the window, its second is refused.
    let mut a = ZeroWindow::connect(server.local_addr()).await;
    assert_eq!(a.open(LIST, std::slice::from_ref(&page), true).await, None);
    assert_eq!(
        a.open(LIST, std::slice::from_ref(&page), true).await,
        Some(EXHAUSTED)
    );
    let held = server.connections().held_bytes();
    assert!(held >= size && held <= PER_CONN, "held {held}");
    // A second connection takes the rest of the server's budget; a third is refused.
    let mut b = ZeroWindow::connect(server.local_addr()).await;
    assert_eq!(b.open(LIST, std::slice::from_ref(&page), true).await, None);
    let mut c = ZeroWindow::connect(server.local_addr()).await;
    assert_eq!(
        c.open(LIST, std::slice::from_ref(&page), true).await,
        Some(EXHAUSTED)
    );
    assert!(server.connections().held_bytes() <= TOTAL);

    // An unread StepStream is bounded the same way: its replies are refused
    // in-band once the budget is spent, and nothing more is held.
    let s = create(&mut honest, create_req(pb::Scenario::FlyToPoint, 1024, 5)).await;
    let agent = join(&mut honest, &s, pb::Role::Evader).await;
    reset(&mut honest, &s, &agent).await.unwrap();
    let step = |id| {
        frame(&pb::StreamRequest {
            request_id: id,
            kind: Some(pb::stream_request::Kind::Step(pb::StepRequest {
                session_id: s.clone(),
                agent_id: agent.clone(),
                actions: actions(1024),
            })),
        })
    };
    let mut d = ZeroWindow::connect(server.local_addr()).await;
    assert_eq!(
        d.open("/uavsim.v1.Simulator/StepStream", &[step(0)], false)
            .await,
        None
    );
    let more: Vec<_> = (1..40).map(step).collect();
    d.send_more(0, &more);
    tokio::time::sleep(Duration::from_millis(500)).await;
    assert!(server.connections().held_bytes() <= TOTAL + 64 * 1024);

    // The reader timeout closes every connection that read nothing, and
    // returns what it held.
    let t0 = Instant::now();
    while !(a.is_closed() && b.is_closed() && d.is_closed()) {
        assert!(
            t0.elapsed() < Duration::from_secs(5),
            "stalled readers not closed"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    tokio::time::sleep(Duration::from_millis(100)).await;
    assert_eq!(server.connections().held_bytes(), 0);
    // The honest client, which reads, was never closed and is served again.
    let listed = honest
        .list_sessions(pb::ListSessionsRequest {
            page_size: 1000,
            page_token: String::new(),
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(listed.sessions.len(), 301);
    drop(c);
    server.shutdown().await;
}
