//! A call cut off by a broken connection is UNAVAILABLE to the client,
//! whatever code tonic gave it; statuses the server sent, stream resets and
//! client-side timeouts keep their codes.
//!
//! The server side is a raw HTTP/2 peer (h2) that misbehaves on purpose, so
//! each way a connection can fail happens every run, not only by chance.

use std::time::Duration;

use tokio::net::{TcpListener, TcpStream};
use tokio::sync::oneshot;
use uavsim_client::proto::simulator_client::SimulatorClient;
use uavsim_client::proto::GetServerInfoRequest;
use uavsim_client::{is_graceful_go_away, Code, Error};

/// Opens stream 1 on a raw h2 connection, then has the server send GOAWAY
/// with `reason` and last-stream-id 0 (it has processed nothing), so the
/// client's stream fails the way a request in flight during a drain does.
/// Returns the client-side h2 error wrapped the way tonic wraps it.
async fn status_of_stream_cut_by_go_away(reason: h2::Reason) -> tonic::Status {
    let listener = TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    let (opened_tx, opened_rx) = oneshot::channel::<()>();
    let (seen_tx, seen_rx) = oneshot::channel::<()>();
    let server = tokio::spawn(async move {
        let (socket, _) = listener.accept().await.unwrap();
        // Wait until the client has opened its stream, so the GOAWAY cannot
        // arrive before it (that would be a refused-to-open error instead).
        opened_rx.await.unwrap();
        let mut conn = h2::server::handshake(socket).await.unwrap();
        conn.abrupt_shutdown(reason);
        // Drive the connection until it has sent the GOAWAY.
        while let Some(accepted) = conn.accept().await {
            drop(accepted);
        }
        // Keep the socket open until the client has read the GOAWAY:
        // closing it with the client's frames unread would send a TCP RST,
        // which could overtake the GOAWAY.
        let _ = seen_rx.await;
        drop(conn);
    });

    let socket = TcpStream::connect(addr).await.unwrap();
    let (send, conn) = h2::client::handshake(socket).await.unwrap();
    let driver = tokio::spawn(async move {
        let _ = conn.await;
    });
    let mut send = send.ready().await.unwrap();
    let request = http::Request::post(format!("http://{addr}/uavsim.v1.Simulator/Step"))
        .header("content-type", "application/grpc")
        .body(())
        .unwrap();
    let (response, _body) = send.send_request(request, false).unwrap();
    opened_tx.send(()).unwrap();
    let err = response
        .await
        .expect_err("the server answered a stream it never processed");
    let _ = seen_tx.send(());
    server.await.unwrap();
    driver.abort();
    assert!(err.is_go_away(), "expected a GOAWAY error, got {err:?}");
    // This is how tonic turns an h2 error of a call into a status: the h2
    // error stays its source.
    tonic::Status::from_error(Box::new(err))
}

/// What happens to each request a raw HTTP/2 server receives.
#[derive(Clone, Copy)]
enum Misbehaviour {
    /// Close the whole connection once the request has arrived.
    DropConnection,
    /// Reset just that stream with RST_STREAM(reason).
    ResetStream(h2::Reason),
    /// Never answer.
    Hang,
}

/// A tonic call (`GetServerInfo`) against a raw HTTP/2 server that
/// misbehaves as told; returns tonic's status.
async fn call_against(misbehaviour: Misbehaviour, timeout: Option<Duration>) -> tonic::Status {
    let listener = TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    let server = tokio::spawn(async move {
        let (socket, _) = listener.accept().await.unwrap();
        let mut conn = h2::server::handshake(socket).await.unwrap();
        let (_request, mut respond) = conn.accept().await.unwrap().unwrap();
        match misbehaviour {
            Misbehaviour::DropConnection => drop(conn),
            Misbehaviour::ResetStream(reason) => {
                respond.send_reset(reason);
                // Keep driving the connection so the reset goes out.
                while let Some(Ok(_)) = conn.accept().await {}
            }
            Misbehaviour::Hang => {
                let _keep = respond;
                while let Some(Ok(_)) = conn.accept().await {}
            }
        }
    });
    let mut endpoint = tonic::transport::Endpoint::from_shared(format!("http://{addr}")).unwrap();
    if let Some(t) = timeout {
        endpoint = endpoint.timeout(t);
    }
    let channel = endpoint.connect().await.unwrap();
    let status = SimulatorClient::new(channel)
        .get_server_info(GetServerInfoRequest {})
        .await
        .expect_err("the raw server never answers with a message");
    server.abort();
    status
}

#[tokio::test]
async fn graceful_go_away_is_unavailable_and_says_nothing_was_applied() {
    let status = status_of_stream_cut_by_go_away(h2::Reason::NO_ERROR).await;
    // tonic's own code for it, which is why the client maps it.
    assert_eq!(status.code(), Code::Internal, "{status:?}");
    assert!(is_graceful_go_away(&status));
    let err = Error::from(status);
    assert_eq!(err.code(), Code::Unavailable, "{err}");
    assert!(err.message().contains("did not apply it"), "{err}");
}

#[tokio::test]
async fn go_away_with_an_error_reason_is_unavailable_but_not_graceful() {
    let status = status_of_stream_cut_by_go_away(h2::Reason::PROTOCOL_ERROR).await;
    assert!(!is_graceful_go_away(&status));
    let err = Error::from(status);
    assert_eq!(err.code(), Code::Unavailable, "{err}");
    assert!(err.message().contains("is unknown"), "{err}");
}

#[tokio::test]
async fn connection_dropped_after_the_request_is_unavailable() {
    let status = call_against(Misbehaviour::DropConnection, None).await;
    assert_ne!(status.code(), Code::Ok);
    assert!(!is_graceful_go_away(&status));
    let err = Error::from(status);
    assert_eq!(err.code(), Code::Unavailable, "{err}");
    assert!(err.message().contains("is unknown"), "{err}");
}

#[tokio::test]
async fn a_stream_reset_keeps_the_grpc_spec_code() {
    // RST_STREAM ends one call, not the connection: the gRPC HTTP/2 spec's
    // reason-to-code table (which tonic follows) stands.
    for (reason, code) in [
        (h2::Reason::CANCEL, Code::Cancelled),
        (h2::Reason::REFUSED_STREAM, Code::Unavailable),
        (h2::Reason::ENHANCE_YOUR_CALM, Code::ResourceExhausted),
        (h2::Reason::INTERNAL_ERROR, Code::Internal),
    ] {
        let status = call_against(Misbehaviour::ResetStream(reason), None).await;
        assert_eq!(Error::from(status).code(), code, "{reason:?}");
    }
}

#[tokio::test]
async fn a_client_timeout_is_not_a_connection_failure() {
    let status = call_against(Misbehaviour::Hang, Some(Duration::from_millis(100))).await;
    let tonic_code = status.code();
    assert_ne!(tonic_code, Code::Unavailable, "{status:?}");
    assert_eq!(Error::from(status).code(), tonic_code);
}

#[test]
fn statuses_the_server_sent_are_untouched() {
    for status in [
        tonic::Status::internal("the server's own INTERNAL"),
        tonic::Status::cancelled("the server's own CANCELLED"),
        tonic::Status::unknown("the server's own UNKNOWN"),
    ] {
        let (code, message) = (status.code(), status.message().to_owned());
        assert!(!is_graceful_go_away(&status));
        let err = Error::from(status);
        assert_eq!(err.code(), code);
        assert_eq!(err.message(), message);
    }
}
