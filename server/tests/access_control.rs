//! Access control against the real server: the bearer token (UNAUTHENTICATED
//! without it or with another, on unary calls and streams; health stays
//! open), TLS and mutual TLS with certificates generated here, and the
//! disconnect watch still working behind TLS.

mod common;

use std::time::Duration;

use bytes::Bytes;
use common::certs::{pki, Pki};
use common::*;
use tonic::service::interceptor::InterceptedService;
use tonic::transport::{Certificate, Channel, ClientTlsConfig, Endpoint, Identity};
use tonic::{Code, Request, Status};
use tonic_health::pb::health_client::HealthClient;
use tonic_health::pb::HealthCheckRequest;
use uavsim_proto::v1 as pb;
use uavsim_proto::v1::simulator_client::SimulatorClient;
use uavsim_server::{BearerToken, ServerConfig, TlsConfig};

const TOKEN: &str = "s3cret-t0ken";

/// Adds `authorization: Bearer <token>` when set.
#[derive(Clone)]
struct WithToken(Option<String>);

impl tonic::service::Interceptor for WithToken {
    fn call(&mut self, mut req: Request<()>) -> Result<Request<()>, Status> {
        if let Some(t) = &self.0 {
            req.metadata_mut()
                .insert("authorization", format!("Bearer {t}").parse().unwrap());
        }
        Ok(req)
    }
}

type TClient = SimulatorClient<InterceptedService<Channel, WithToken>>;

fn sim(channel: Channel, token: Option<&str>) -> TClient {
    SimulatorClient::with_interceptor(channel, WithToken(token.map(str::to_string)))
}

async fn plain(addr: std::net::SocketAddr) -> Channel {
    Endpoint::from_shared(format!("http://{addr}"))
        .unwrap()
        .connect()
        .await
        .unwrap()
}

async fn health(channel: Channel) -> Result<i32, Status> {
    HealthClient::new(channel)
        .check(HealthCheckRequest {
            service: String::new(),
        })
        .await
        .map(|r| r.into_inner().status)
}

/// Create, join, reset, two steps, a stream step: the whole path works.
async fn exercise(c: &mut TClient) {
    let created = c
        .create_session(create_req(pb::Scenario::FlyToPoint, 2, 1))
        .await
        .unwrap()
        .into_inner();
    common::remember(&created);
    let s = created.session_id;
    let a = c
        .join_session(pb::JoinSessionRequest {
            credential: common::cred(&s),
            session_id: s.clone(),
            role: pb::Role::Evader as i32,
        })
        .await
        .unwrap()
        .into_inner()
        .agent_id;
    c.reset(pb::ResetRequest {
        session_id: s.clone(),
        agent_id: a.clone(),
        mask: Bytes::new(),
        seed: None,
    })
    .await
    .unwrap();
    let step = pb::StepRequest {
        session_id: s.clone(),
        agent_id: a.clone(),
        actions: actions(2),
        shared_results: false,
    };
    assert_eq!(c.step(step.clone()).await.unwrap().into_inner().tick, 2);
    let out = c
        .step_stream(tokio_stream::iter(vec![pb::StreamRequest {
            request_id: 7,
            kind: Some(pb::stream_request::Kind::Step(step)),
        }]))
        .await
        .unwrap();
    let mut out = out.into_inner();
    let r = out.message().await.unwrap().unwrap();
    assert_eq!(r.request_id, 7);
    assert!(matches!(r.kind, Some(pb::stream_response::Kind::Step(_))));
    c.close_session(common::close_req(&s)).await.unwrap();
}

#[tokio::test]
async fn bearer_token_is_required_except_for_health() {
    let mut cfg = config();
    cfg.token = Some(BearerToken::new(TOKEN).unwrap());
    let server = start_with(cfg).await;
    let ch = plain(server.local_addr()).await;

    // No token: every Simulator RPC (unary and stream) is refused.
    let mut anon = sim(ch.clone(), None);
    assert_status(
        anon.get_server_info(pb::GetServerInfoRequest {}).await,
        Code::Unauthenticated,
        "missing authorization",
    );
    assert_status(
        anon.create_session(create_req(pb::Scenario::FlyToPoint, 1, 0))
            .await,
        Code::Unauthenticated,
        "missing authorization",
    );
    assert_status(
        anon.step_stream(tokio_stream::iter(Vec::<pb::StreamRequest>::new()))
            .await,
        Code::Unauthenticated,
        "",
    );
    assert_eq!(server.registry().len(), 0, "nothing was created");
    // Another token, or another scheme.
    let mut wrong = sim(ch.clone(), Some("s3cret-t0kem"));
    assert_status(
        wrong.list_sessions(common::list_req()).await,
        Code::Unauthenticated,
        "invalid bearer token",
    );
    let mut longer = sim(ch.clone(), Some("s3cret-t0ken-and-more"));
    assert_status(
        longer.list_sessions(common::list_req()).await,
        Code::Unauthenticated,
        "invalid bearer token",
    );
    let mut basic = SimulatorClient::with_interceptor(ch.clone(), |mut r: Request<()>| {
        r.metadata_mut()
            .insert("authorization", format!("Basic {TOKEN}").parse().unwrap());
        Ok(r)
    });
    assert_status(
        basic.list_sessions(common::list_req()).await,
        Code::Unauthenticated,
        "Bearer",
    );
    // Health needs no token (probes).
    assert_eq!(health(ch.clone()).await.unwrap(), 1, "SERVING");
    // The right token: everything works on the same connection.
    let mut ok = sim(ch, Some(TOKEN));
    exercise(&mut ok).await;
    assert!(server.metrics().errors_with(Code::Unauthenticated) >= 6);
    server.shutdown().await;
}

fn tls_server_config(p: &Pki, mutual: bool) -> ServerConfig {
    let mut cfg = config();
    cfg.tls = Some(TlsConfig {
        cert_pem: p.server_cert_pem.clone().into_bytes(),
        key_pem: p.server_key_pem.clone().into_bytes(),
        client_ca_pem: mutual.then(|| p.ca_pem.clone().into_bytes()),
    });
    cfg
}

async fn tls_channel(
    host: &str,
    port: u16,
    ca: Option<&str>,
    identity: Option<(&str, &str)>,
) -> Result<Channel, tonic::transport::Error> {
    let mut tls = ClientTlsConfig::new().domain_name("localhost");
    if let Some(ca) = ca {
        tls = tls.ca_certificate(Certificate::from_pem(ca));
    }
    if let Some((c, k)) = identity {
        tls = tls.identity(Identity::from_pem(c, k));
    }
    Endpoint::from_shared(format!("https://{host}:{port}"))
        .unwrap()
        .connect_timeout(Duration::from_secs(5))
        .tls_config(tls)?
        .connect()
        .await
}

/// The call fails one way or another (handshake refused at connect or at
/// the first call).
async fn refused(ch: Result<Channel, tonic::transport::Error>) {
    if let Ok(ch) = ch {
        let e = sim(ch, Some(TOKEN))
            .get_server_info(pb::GetServerInfoRequest {})
            .await
            .unwrap_err();
        // TLS 1.3 reports a refused client certificate after the handshake,
        // as a transport error on the first call.
        assert!(
            matches!(e.code(), Code::Unavailable | Code::Unknown),
            "{e:?}"
        );
    }
}

#[tokio::test]
async fn tls_with_token() {
    let p = pki();
    let mut cfg = tls_server_config(&p, false);
    cfg.token = Some(BearerToken::new(TOKEN).unwrap());
    let server = start_with(cfg).await;
    let port = server.local_addr().port();

    let ch = tls_channel("127.0.0.1", port, Some(&p.ca_pem), None)
        .await
        .unwrap();
    assert_eq!(health(ch.clone()).await.unwrap(), 1);
    assert_status(
        sim(ch.clone(), None)
            .get_server_info(pb::GetServerInfoRequest {})
            .await,
        Code::Unauthenticated,
        "missing authorization",
    );
    exercise(&mut sim(ch, Some(TOKEN))).await;

    // Not trusting the CA fails the handshake; plain text to a TLS port fails.
    refused(tls_channel("127.0.0.1", port, None, None).await).await;
    let e = sim(plain(server.local_addr()).await, Some(TOKEN))
        .get_server_info(pb::GetServerInfoRequest {})
        .await
        .unwrap_err();
    assert!(
        matches!(e.code(), Code::Unavailable | Code::Unknown | Code::Internal),
        "{e:?}"
    );
    server.shutdown().await;
}

#[tokio::test]
async fn mutual_tls_requires_a_client_certificate_from_the_ca() {
    let p = pki();
    let server = start_with(tls_server_config(&p, true)).await;
    let port = server.local_addr().port();

    // No client certificate, or one from another CA: refused.
    refused(tls_channel("localhost", port, Some(&p.ca_pem), None).await).await;
    refused(
        tls_channel(
            "localhost",
            port,
            Some(&p.ca_pem),
            Some((&p.rogue_client_cert_pem, &p.rogue_client_key_pem)),
        )
        .await,
    )
    .await;
    // The CA's client certificate: served (no token configured here).
    let ch = tls_channel(
        "localhost",
        port,
        Some(&p.ca_pem),
        Some((&p.client_cert_pem, &p.client_key_pem)),
    )
    .await
    .unwrap();
    exercise(&mut sim(ch, None)).await;
    server.shutdown().await;
}

#[tokio::test]
async fn partner_disconnect_is_seen_behind_tls() {
    let p = pki();
    let server = start_with(tls_server_config(&p, false)).await;
    let port = server.local_addr().port();
    let connect = || async {
        sim(
            tls_channel("127.0.0.1", port, Some(&p.ca_pem), None)
                .await
                .unwrap(),
            None,
        )
    };
    let mut ce = connect().await;
    let mut ci = connect().await;
    let created = ce
        .create_session(create_req(pb::Scenario::Intercept, 1, 3))
        .await
        .unwrap()
        .into_inner();
    common::remember(&created);
    let s = created.session_id;
    let join = |role: pb::Role| pb::JoinSessionRequest {
        credential: common::cred(&s),
        session_id: s.clone(),
        role: role as i32,
    };
    let e = ce
        .join_session(join(pb::Role::Evader))
        .await
        .unwrap()
        .into_inner()
        .agent_id;
    let i = ci
        .join_session(join(pb::Role::Interceptor))
        .await
        .unwrap()
        .into_inner()
        .agent_id;
    let reset = |agent: String| pb::ResetRequest {
        session_id: s.clone(),
        agent_id: agent,
        mask: Bytes::new(),
        seed: None,
    };
    let (mut ce2, mut ci2) = (ce.clone(), ci.clone());
    let (re, ri) = tokio::join!(ce2.reset(reset(e.clone())), ci2.reset(reset(i)));
    re.unwrap();
    ri.unwrap();
    drop((ce2, ci2));
    // The interceptor's connection goes away while the evader waits in a tick.
    let waiting = tokio::spawn({
        let s = s.clone();
        async move {
            ce.step(pb::StepRequest {
                session_id: s,
                agent_id: e,
                actions: actions(1),
                shared_results: false,
            })
            .await
        }
    });
    tokio::time::sleep(Duration::from_millis(200)).await;
    drop(ci);
    let r = tokio::time::timeout(Duration::from_secs(5), waiting)
        .await
        .expect("the evader is not left hanging")
        .unwrap();
    assert_status(r, Code::Aborted, "disconnected");
    server.shutdown().await;
}
