//! Health.List (gRPC proposal A90) returns the server's and the Simulator's
//! status; Check of a service the server does not report on is NOT_FOUND;
//! Watch of one is SERVICE_UNKNOWN; at shutdown every Watch says
//! NOT_SERVING once and ends, so watches never hold the shutdown up.

mod common;

use std::time::Duration;

use common::*;
use tokio_stream::StreamExt;
use tonic::transport::Channel;
use tonic::Code;
use uavsim_proto::health::health_check_response::ServingStatus;
use uavsim_proto::health::health_client::HealthClient;
use uavsim_proto::health::{HealthCheckRequest, HealthListRequest};

async fn health(server: &uavsim_server::Server) -> HealthClient<Channel> {
    let ch = Channel::from_shared(format!("http://{}", server.local_addr()))
        .unwrap()
        .connect()
        .await
        .unwrap();
    HealthClient::new(ch)
}

fn req(service: &str) -> HealthCheckRequest {
    HealthCheckRequest {
        service: service.into(),
    }
}

#[tokio::test]
async fn list_names_the_server_and_the_simulator() {
    let server = start().await;
    let mut h = health(&server).await;
    let list = h.list(HealthListRequest {}).await.unwrap().into_inner();
    let mut names: Vec<(&str, i32)> = list
        .statuses
        .iter()
        .map(|(k, v)| (k.as_str(), v.status))
        .collect();
    names.sort();
    let serving = ServingStatus::Serving as i32;
    assert_eq!(
        names,
        vec![("", serving), (uavsim_server::SIMULATOR_SERVICE, serving)]
    );
    server.shutdown().await;
}

#[tokio::test]
async fn unknown_services_are_not_found_and_unknown_to_watch() {
    let server = start().await;
    let mut h = health(&server).await;
    assert_status(
        h.check(req("no.such.Service")).await,
        Code::NotFound,
        "no.such.Service",
    );
    let mut w = h.watch(req("no.such.Service")).await.unwrap().into_inner();
    assert_eq!(
        w.next().await.unwrap().unwrap().status,
        ServingStatus::ServiceUnknown as i32
    );
    // A watch does not make the service known.
    let list = h.list(HealthListRequest {}).await.unwrap().into_inner();
    assert!(!list.statuses.contains_key("no.such.Service"));
    drop(w);
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn watches_end_at_shutdown() {
    let server = start().await;
    let mut h = health(&server).await;
    let mut w = h.watch(req("")).await.unwrap().into_inner();
    assert_eq!(
        w.next().await.unwrap().unwrap().status,
        ServingStatus::Serving as i32
    );
    server.shutdown_handle().shutdown();
    assert_eq!(
        w.next().await.unwrap().unwrap().status,
        ServingStatus::NotServing as i32
    );
    let end = tokio::time::timeout(Duration::from_secs(2), w.next())
        .await
        .expect("the watch ends at shutdown");
    assert!(end.is_none(), "{end:?}");
    server.wait().await;
}
