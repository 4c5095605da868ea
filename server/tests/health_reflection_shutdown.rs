//! gRPC health (SERVING, then NOT_SERVING on shutdown), reflection v1 and
//! v1alpha listing the Simulator, and a graceful shutdown that ends open
//! streams with UNAVAILABLE and finishes within the grace period.

mod common;

use std::time::{Duration, Instant};

use common::*;
use tokio_stream::StreamExt;
use tonic::transport::Channel;
use tonic_health::pb::health_check_response::ServingStatus;
use tonic_health::pb::health_client::HealthClient;
use tonic_health::pb::HealthCheckRequest;
use uavsim_proto::v1 as pb;

const SIM: &str = "uavsim.v1.Simulator";

async fn channel(server: &uavsim_server::Server) -> Channel {
    Channel::from_shared(format!("http://{}", server.local_addr()))
        .unwrap()
        .connect()
        .await
        .unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn reflection_lists_the_services() {
    let server = start().await;
    let ch = channel(&server).await;
    {
        use tonic_reflection::pb::v1::server_reflection_client::ServerReflectionClient;
        use tonic_reflection::pb::v1::server_reflection_request::MessageRequest;
        use tonic_reflection::pb::v1::server_reflection_response::MessageResponse;
        use tonic_reflection::pb::v1::ServerReflectionRequest;
        let mut c = ServerReflectionClient::new(ch.clone());
        let req = ServerReflectionRequest {
            host: String::new(),
            message_request: Some(MessageRequest::ListServices(String::new())),
        };
        let mut resp = c
            .server_reflection_info(tokio_stream::iter([req]))
            .await
            .unwrap()
            .into_inner();
        let msg = resp.next().await.unwrap().unwrap();
        let Some(MessageResponse::ListServicesResponse(list)) = msg.message_response else {
            panic!("unexpected {msg:?}");
        };
        let names: Vec<String> = list.service.into_iter().map(|s| s.name).collect();
        assert!(names.iter().any(|n| n == SIM), "{names:?}");
        assert!(
            names.iter().any(|n| n == "grpc.health.v1.Health"),
            "{names:?}"
        );
    }
    {
        use tonic_reflection::pb::v1alpha::server_reflection_client::ServerReflectionClient;
        use tonic_reflection::pb::v1alpha::server_reflection_request::MessageRequest;
        use tonic_reflection::pb::v1alpha::server_reflection_response::MessageResponse;
        use tonic_reflection::pb::v1alpha::ServerReflectionRequest;
        let mut c = ServerReflectionClient::new(ch);
        let req = ServerReflectionRequest {
            host: String::new(),
            message_request: Some(MessageRequest::FileContainingSymbol(SIM.into())),
        };
        let mut resp = c
            .server_reflection_info(tokio_stream::iter([req]))
            .await
            .unwrap()
            .into_inner();
        let msg = resp.next().await.unwrap().unwrap();
        assert!(matches!(
            msg.message_response,
            Some(MessageResponse::FileDescriptorResponse(_))
        ));
    }
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn graceful_shutdown() {
    let mut cfg = config();
    cfg.shutdown_grace = Duration::from_secs(3);
    let server = start_with(cfg).await;
    let ch = channel(&server).await;
    let mut health = HealthClient::new(ch.clone());
    let check = |svc: &str| HealthCheckRequest {
        service: svc.into(),
    };
    let st = health.check(check(SIM)).await.unwrap().into_inner().status;
    assert_eq!(st, ServingStatus::Serving as i32);
    let mut watch = health.watch(check(SIM)).await.unwrap().into_inner();
    assert_eq!(
        watch.next().await.unwrap().unwrap().status,
        ServingStatus::Serving as i32
    );

    // An open stream with one step answered.
    let mut c = client(&server).await;
    let (s, a, _) = ready_session(&mut c, 1, 0).await;
    let (tx, rx) = tokio::sync::mpsc::channel(4);
    let mut resp = c
        .step_stream(tokio_stream::wrappers::ReceiverStream::new(rx))
        .await
        .unwrap()
        .into_inner();
    tx.send(pb::StreamRequest {
        request_id: 1,
        kind: Some(pb::stream_request::Kind::Step(pb::StepRequest {
            session_id: s,
            agent_id: a,
            actions: actions(1),
            shared_results: false,
        })),
    })
    .await
    .unwrap();
    assert!(resp.next().await.unwrap().is_ok());

    let handle = server.shutdown_handle();
    let t0 = Instant::now();
    handle.shutdown();
    // Health goes NOT_SERVING.
    assert_eq!(
        watch.next().await.unwrap().unwrap().status,
        ServingStatus::NotServing as i32
    );
    drop(watch);
    // The open stream ends with UNAVAILABLE.
    let end = resp.next().await.unwrap();
    assert_eq!(end.unwrap_err().code(), tonic::Code::Unavailable);
    drop(resp);
    drop(tx);
    server.wait().await;
    assert!(t0.elapsed() < Duration::from_secs(4), "{:?}", t0.elapsed());
}
