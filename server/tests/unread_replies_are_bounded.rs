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
const LIST: &str = "/uavsim.v1.Simulator/ListSessions";
const EXHAUSTED: i32 = tonic::Code::ResourceExhausted as i32;

fn page_req() -> pb::ListSessionsRequest {
    pb::ListSessionsRequest {
        page_size: 1000,
        page_token: String::new(),
    }
}

async fn wait_closed(conns: &[&ZeroWindow]) {
    let t0 = Instant::now();
    while !conns.iter().all(|c| c.is_closed()) {
        assert!(
            t0.elapsed() < Duration::from_secs(5),
            "stalled readers not closed"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    tokio::time::sleep(Duration::from_millis(100)).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn unread_pages_stay_within_the_budgets_and_time_out() {
    let mut cfg = config();
    cfg.reply_budget_per_connection = PER_CONN;
    // Three pages of 0.69-0.76 MB fit, a fourth does not.
    let total = PER_CONN * 5 / 2;
    cfg.reply_budget_total = total;
    cfg.reader_timeout = Duration::from_millis(1500);
    let server = start_with(cfg).await;
    let mut honest = client(&server).await;
    for i in 0..300 {
        create(&mut honest, create_req(pb::Scenario::FlyToPoint, 1, i)).await;
    }
    let size = honest
        .list_sessions(page_req())
        .await
        .unwrap()
        .into_inner()
        .encoded_len();
    assert!(
        size > PER_CONN * 6 / 10 && size < PER_CONN * 8 / 10,
        "a page of {size} bytes"
    );
    let page = frame(&page_req());
    let one = std::slice::from_ref(&page);

    // One connection: its first page waits for the window, its second is refused.
    let mut a = ZeroWindow::connect(server.local_addr()).await;
    assert_eq!(a.open(LIST, one, true).await, None);
    assert_eq!(a.open(LIST, one, true).await, Some(EXHAUSTED));
    let held = server.connections().held_bytes();
    // (idle_ms values differ by a few bytes between the two listings)
    assert!(
        held >= size * 9 / 10 && held <= PER_CONN,
        "held {held}, page {size}"
    );
    // Two more connections take most of the server's budget; a fourth is refused.
    let mut b = ZeroWindow::connect(server.local_addr()).await;
    assert_eq!(b.open(LIST, one, true).await, None);
    let mut c = ZeroWindow::connect(server.local_addr()).await;
    assert_eq!(c.open(LIST, one, true).await, None);
    let mut d = ZeroWindow::connect(server.local_addr()).await;
    assert_eq!(d.open(LIST, one, true).await, Some(EXHAUSTED));
    assert!(server.connections().held_bytes() <= total);

    // The reader timeout closes every connection that read nothing, and
    // returns what it held; the honest client, which reads, is served.
    wait_closed(&[&a, &b, &c]).await;
    assert_eq!(server.connections().held_bytes(), 0);
    let listed = honest.list_sessions(page_req()).await.unwrap().into_inner();
    assert_eq!(listed.sessions.len(), 300);
    drop(d);
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_unread_step_stream_is_bounded_and_times_out() {
    let mut cfg = config();
    cfg.reply_budget_per_connection = PER_CONN;
    cfg.reader_timeout = Duration::from_millis(1500);
    let server = start_with(cfg).await;
    let mut honest = client(&server).await;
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
                shared_results: false,
            })),
        })
    };
    // Each reply is about 245 KB: four fit the connection's budget, the
    // rest are refused in-band, and nothing more is held.
    let mut d = ZeroWindow::connect(server.local_addr()).await;
    assert_eq!(
        d.open("/uavsim.v1.Simulator/StepStream", &[step(0)], false)
            .await,
        None
    );
    let more: Vec<_> = (1..40).map(step).collect();
    d.send_more(0, &more);
    tokio::time::sleep(Duration::from_millis(500)).await;
    let held = server.connections().held_bytes();
    assert!(held > 0 && held <= PER_CONN + 64 * 1024, "held {held}");
    // Another agent's session steps meanwhile.
    let (o, oa, _) = ready_session(&mut honest, 1, 6).await;
    step_once(&mut honest, &o, &oa).await;
    wait_closed(&[&d]).await;
    assert_eq!(server.connections().held_bytes(), 0);
    server.shutdown().await;
}

async fn step_once(c: &mut Client, s: &str, a: &str) {
    step(c, s, a, actions(1)).await.unwrap();
}
