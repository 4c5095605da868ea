//! Bearer tokens and TLS against the real `SimulatorService`, served here
//! by a tonic server that checks the token (and, with the `tls` feature,
//! terminates TLS with the test-only certificates of `tests/tls/`). The
//! uavsim-server binary does neither yet; these tests pin the client's half.

use std::sync::Arc;
use std::time::Duration;

use tokio::net::TcpListener;
use tokio_stream::wrappers::TcpListenerStream;
use tokio_util::sync::CancellationToken;
use tonic::{Request, Status};
use uavsim_client::proto::simulator_server::SimulatorServer;
use uavsim_client::{Client, ClientOptions, Code, Role, Scenario, SessionConfig};
use uavsim_server::{Registry, RegistryLimits, ServerConfig, SessionOptions, SimulatorService};

const TOKEN: &str = "s3cret-t0ken";

fn service() -> SimulatorService {
    let cfg = ServerConfig::default();
    let registry = Arc::new(Registry::new(RegistryLimits {
        max_sessions: 16,
        max_worlds_per_session: 64,
        max_message_bytes: cfg.max_message_bytes,
        session: SessionOptions {
            barrier_deadline: Duration::from_secs(5),
            inline_step_max_worlds: cfg.inline_step_max_worlds,
        },
    }));
    SimulatorService::new(registry, cfg.limits(), CancellationToken::new())
}

#[allow(clippy::result_large_err)]
fn check_token(req: Request<()>) -> Result<Request<()>, Status> {
    match req
        .metadata()
        .get("authorization")
        .and_then(|v| v.to_str().ok())
    {
        Some(v) if v == format!("Bearer {TOKEN}") => Ok(req),
        Some(_) => Err(Status::unauthenticated("bad token")),
        None => Err(Status::unauthenticated("missing authorization")),
    }
}

/// Serves the service behind the token check on a free port; returns the port.
async fn serve(builder: tonic::transport::Server) -> u16 {
    let listener = TcpListener::bind("127.0.0.1:0").await.unwrap();
    let port = listener.local_addr().unwrap().port();
    let mut builder = builder;
    let router = builder.add_service(SimulatorServer::with_interceptor(service(), check_token));
    tokio::spawn(router.serve_with_incoming(TcpListenerStream::new(listener)));
    port
}

async fn exercise(client: &Client) {
    let session = client
        .create_session(SessionConfig::new(Scenario::FlyToPoint).num_worlds(2))
        .await
        .unwrap();
    let agent = session.join(Role::Evader).await.unwrap();
    agent.reset(None, None).await.unwrap();
    agent.step(&[0.6; 4]).await.unwrap();
    // The interceptor covers streams too.
    let mut stream = agent.stream().await.unwrap();
    assert_eq!(
        stream.step(&[0.6; 4]).await.unwrap().episode_steps,
        vec![2, 2]
    );
    stream.finish().await.unwrap();
    session.close().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bearer_token_reaches_the_server() {
    let port = serve(tonic::transport::Server::builder()).await;
    let addr = format!("127.0.0.1:{port}");

    let anonymous = Client::connect(&addr).await.unwrap();
    let e = anonymous.server_info().await.unwrap_err();
    assert_eq!(e.code(), Code::Unauthenticated, "{e}");
    assert_eq!(e.message(), "missing authorization");

    let wrong = Client::connect_with(&addr, ClientOptions::default().bearer_token("nope"))
        .await
        .unwrap();
    let e = wrong.server_info().await.unwrap_err();
    assert_eq!(e.code(), Code::Unauthenticated, "{e}");
    let e = wrong
        .create_session(SessionConfig::new(Scenario::FlyToPoint))
        .await
        .unwrap_err();
    assert_eq!(e.code(), Code::Unauthenticated, "{e}");

    let ok = Client::connect_with(&addr, ClientOptions::default().bearer_token(TOKEN))
        .await
        .unwrap();
    assert_eq!(
        ok.server_info().await.unwrap().protocol_version,
        "uavsim.v1"
    );
    exercise(&ok).await;
}

#[cfg(feature = "tls")]
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn tls_with_token() {
    use tonic::transport::{Identity, ServerTlsConfig};
    use uavsim_client::TlsOptions;
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/tls/");
    let read = |f: &str| std::fs::read(format!("{dir}{f}")).unwrap();
    let identity = Identity::from_pem(read("server.pem"), read("server.key"));
    let builder = tonic::transport::Server::builder()
        .tls_config(ServerTlsConfig::new().identity(identity))
        .unwrap();
    let port = serve(builder).await;

    let tls = TlsOptions {
        ca_certificate_pem: Some(read("ca.pem")),
        ..TlsOptions::default()
    };
    let opts = ClientOptions::default()
        .bearer_token(TOKEN)
        .tls(tls.clone());
    // host:port becomes https://host:port when TLS is set.
    let client = Client::connect_with(format!("localhost:{port}"), opts.clone())
        .await
        .unwrap();
    exercise(&client).await;
    // An IP address with the certificate's name given explicitly.
    let by_ip = ClientOptions::default()
        .bearer_token(TOKEN)
        .tls(TlsOptions {
            domain_name: Some("localhost".into()),
            ..tls
        });
    let client = Client::connect_with(format!("127.0.0.1:{port}"), by_ip)
        .await
        .unwrap();
    assert_eq!(
        client.server_info().await.unwrap().protocol_version,
        "uavsim.v1"
    );

    // Untrusted (no CA given) fails the handshake; plain text to a TLS port fails too.
    let untrusted = ClientOptions::default()
        .bearer_token(TOKEN)
        .tls(TlsOptions::default());
    match Client::connect_with(format!("localhost:{port}"), untrusted).await {
        Err(e) => assert_eq!(e.code(), Code::Unavailable, "{e:?}"),
        Ok(c) => assert_eq!(c.server_info().await.unwrap_err().code(), Code::Unavailable),
    }
    let plain = Client::connect_with(
        format!("127.0.0.1:{port}"),
        ClientOptions::default().bearer_token(TOKEN),
    )
    .await;
    match plain {
        Err(e) => assert_eq!(e.code(), Code::Unavailable, "{e:?}"),
        Ok(c) => assert!(c.server_info().await.is_err()),
    }
}
