//! Bearer tokens, TLS and mutual TLS against the real uavsim server
//! (`ServerConfig::token` / `ServerConfig::tls`, what `--token`,
//! `--tls-cert`, `--tls-key` and `--tls-client-ca` set), with certificates
//! generated here by rcgen. The TLS tests need this crate's `tls` feature:
//! `cargo test -p uavsim-client --features tls --test auth_tls`.

#[allow(dead_code)]
#[path = "../../../server/tests/common/certs.rs"]
mod certs;
mod common;

use common::TestServer;
use uavsim_client::{Client, ClientOptions, Code, Role, Scenario, SessionConfig};
use uavsim_server::BearerToken;

const TOKEN: &str = "s3cret-t0ken";

async fn exercise(client: &Client) {
    let session = client
        .create_session(SessionConfig::new(Scenario::FlyToPoint).num_worlds(2))
        .await
        .unwrap();
    let agent = session.join(Role::Evader).await.unwrap();
    agent.reset(None, None).await.unwrap();
    agent.step(&[0.6; 4]).await.unwrap();
    // The token covers streams too.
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
    let server = TestServer::start_with(|c| c.token = Some(BearerToken::new(TOKEN).unwrap())).await;
    let addr = server.addr.clone();

    let anonymous = Client::connect(&addr).await.unwrap();
    let e = anonymous.server_info().await.unwrap_err();
    assert_eq!(e.code(), Code::Unauthenticated, "{e}");
    assert!(e.message().contains("missing authorization"), "{e}");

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
    server.stop().await;
}

#[cfg(feature = "tls")]
fn tls_config(p: &certs::Pki, mutual: bool) -> uavsim_server::TlsConfig {
    uavsim_server::TlsConfig {
        cert_pem: p.server_cert_pem.clone().into_bytes(),
        key_pem: p.server_key_pem.clone().into_bytes(),
        client_ca_pem: mutual.then(|| p.ca_pem.clone().into_bytes()),
    }
}

/// Connecting fails, or the first call does (a refused handshake).
#[cfg(feature = "tls")]
async fn refused(addr: String, opts: ClientOptions) {
    match Client::connect_with(addr, opts).await {
        Err(e) => assert!(
            !matches!(e.code(), Code::Ok | Code::Unauthenticated),
            "{e:?}"
        ),
        Ok(c) => {
            let e = c.server_info().await.unwrap_err();
            // The handshake is refused below gRPC: whatever transport code
            // it surfaces as (UNAVAILABLE, UNKNOWN, INTERNAL for an h2
            // GOAWAY, CANCELLED for a closed connection), never a reply.
            assert!(
                !matches!(e.code(), Code::Ok | Code::Unauthenticated),
                "{e:?}"
            );
        }
    }
}

#[cfg(feature = "tls")]
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn tls_with_token() {
    use uavsim_client::TlsOptions;
    let p = certs::pki();
    let server = TestServer::start_with(|c| {
        c.token = Some(BearerToken::new(TOKEN).unwrap());
        c.tls = Some(tls_config(&p, false));
    })
    .await;
    let port = server.addr.rsplit(':').next().unwrap().to_string();

    let tls = TlsOptions {
        ca_certificate_pem: Some(p.ca_pem.clone().into_bytes()),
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
            ..tls.clone()
        });
    let client = Client::connect_with(format!("127.0.0.1:{port}"), by_ip)
        .await
        .unwrap();
    assert_eq!(
        client.server_info().await.unwrap().protocol_version,
        "uavsim.v1"
    );
    // TLS but no token: UNAUTHENTICATED from the server itself.
    let no_token = Client::connect_with(
        format!("localhost:{port}"),
        ClientOptions::default().tls(tls),
    )
    .await
    .unwrap();
    assert_eq!(
        no_token.server_info().await.unwrap_err().code(),
        Code::Unauthenticated
    );

    // Untrusted (no CA given) fails the handshake; plain text to a TLS port fails too.
    refused(
        format!("localhost:{port}"),
        ClientOptions::default()
            .bearer_token(TOKEN)
            .tls(TlsOptions::default()),
    )
    .await;
    refused(
        format!("127.0.0.1:{port}"),
        ClientOptions::default().bearer_token(TOKEN),
    )
    .await;
    server.stop().await;
}

#[cfg(feature = "tls")]
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn mutual_tls() {
    use uavsim_client::TlsOptions;
    let p = certs::pki();
    let server = TestServer::start_with(|c| c.tls = Some(tls_config(&p, true))).await;
    let addr = format!("localhost:{}", server.addr.rsplit(':').next().unwrap());
    let base = TlsOptions {
        ca_certificate_pem: Some(p.ca_pem.clone().into_bytes()),
        ..TlsOptions::default()
    };
    // Without a client certificate, or with one of another CA: refused.
    refused(addr.clone(), ClientOptions::default().tls(base.clone())).await;
    refused(
        addr.clone(),
        ClientOptions::default().tls(TlsOptions {
            client_identity_pem: Some((
                p.rogue_client_cert_pem.clone().into_bytes(),
                p.rogue_client_key_pem.clone().into_bytes(),
            )),
            ..base.clone()
        }),
    )
    .await;
    let client = Client::connect_with(
        addr,
        ClientOptions::default().tls(TlsOptions {
            client_identity_pem: Some((
                p.client_cert_pem.clone().into_bytes(),
                p.client_key_pem.clone().into_bytes(),
            )),
            ..base
        }),
    )
    .await
    .unwrap();
    exercise(&client).await;
    server.stop().await;
}
