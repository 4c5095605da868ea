//! `uavsim-server healthcheck`: one call to a running server's gRPC health
//! service (the container image's HEALTHCHECK). Part of the binary
//! (`main.rs`), not of the library.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;

use clap::Args as ClapArgs;

use super::read;

/// The health probe's flags.
#[derive(Debug, ClapArgs)]
pub(super) struct HealthArgs {
    /// The server's address: host:port, http://host:port or https://host:port.
    /// Default: UAVSIM_LISTEN's port on loopback (so that a container's probe
    /// follows its server's --listen), else 127.0.0.1:50051.
    #[arg(long)]
    address: Option<String>,
    /// Seconds to wait for the answer (connecting included).
    #[arg(long, default_value_t = 3.0)]
    timeout: f64,
    /// The service to ask about ("" is the whole server).
    #[arg(long, default_value = "")]
    service: String,
    /// PEM of the CA that signs the server's certificate: connect with TLS.
    #[arg(long)]
    ca_cert: Option<PathBuf>,
    /// The name to verify the server's certificate against (default: the address's host).
    #[arg(long)]
    domain: Option<String>,
    /// Client certificate (PEM) for a server that requires mutual TLS.
    #[arg(long, requires = "client_key")]
    client_cert: Option<PathBuf>,
    /// Client private key (PEM) for mutual TLS.
    #[arg(long, requires = "client_cert")]
    client_key: Option<PathBuf>,
}

/// Where the health probe calls when no --address is given: the port of
/// `listen` (the server's UAVSIM_LISTEN) on loopback when it is a wildcard or
/// loopback address, the address itself otherwise; without one, the
/// server's default.
fn probe_address(listen: Option<&str>) -> String {
    let Some(listen) = listen.map(str::trim).filter(|l| !l.is_empty()) else {
        return "127.0.0.1:50051".to_string();
    };
    match listen.parse::<SocketAddr>() {
        Ok(a) if a.ip().is_unspecified() && a.is_ipv6() => format!("[::1]:{}", a.port()),
        Ok(a) if a.ip().is_unspecified() => format!("127.0.0.1:{}", a.port()),
        _ => listen.to_string(),
    }
}

/// Asks the server's health service once; exit 0 when it is SERVING.
pub(super) async fn run(h: HealthArgs) -> std::process::ExitCode {
    use uavsim_proto::health::health_check_response::ServingStatus;
    use uavsim_proto::health::health_client::HealthClient;
    use uavsim_proto::health::HealthCheckRequest;
    let fail = |msg: String| {
        eprintln!("uavsim-server healthcheck: {msg}");
        std::process::ExitCode::FAILURE
    };
    let timeout = match Duration::try_from_secs_f64(h.timeout) {
        Ok(t) => t,
        Err(e) => return fail(format!("--timeout: {e}")),
    };
    let address = h
        .address
        .clone()
        .unwrap_or_else(|| probe_address(std::env::var("UAVSIM_LISTEN").ok().as_deref()));
    let tls = h.ca_cert.is_some() || address.starts_with("https://");
    let uri = if address.contains("://") {
        address.clone()
    } else if tls {
        format!("https://{address}")
    } else {
        format!("http://{address}")
    };
    let check = async {
        let mut endpoint = tonic::transport::Endpoint::from_shared(uri.clone())
            .map_err(|e| format!("--address {uri}: {e}"))?
            .connect_timeout(timeout)
            .timeout(timeout);
        if tls {
            let mut cfg = tonic::transport::ClientTlsConfig::new();
            if let Some(p) = &h.ca_cert {
                cfg = cfg
                    .ca_certificate(tonic::transport::Certificate::from_pem(read("ca-cert", p)?));
            }
            if let Some(d) = &h.domain {
                cfg = cfg.domain_name(d.clone());
            }
            if let (Some(c), Some(k)) = (&h.client_cert, &h.client_key) {
                cfg = cfg.identity(tonic::transport::Identity::from_pem(
                    read("client-cert", c)?,
                    read("client-key", k)?,
                ));
            }
            endpoint = endpoint.tls_config(cfg).map_err(|e| format!("TLS: {e}"))?;
        }
        let channel = endpoint
            .connect()
            .await
            .map_err(|e| format!("cannot connect to {uri}: {e}"))?;
        let status = HealthClient::new(channel)
            .check(HealthCheckRequest {
                service: h.service.clone(),
            })
            .await
            .map_err(|s| format!("{uri}: {:?}: {}", s.code(), s.message()))?
            .into_inner()
            .status();
        Ok::<_, String>(status)
    };
    match tokio::time::timeout(timeout, check).await {
        Ok(Ok(ServingStatus::Serving)) => {
            println!("SERVING");
            std::process::ExitCode::SUCCESS
        }
        Ok(Ok(other)) => fail(format!("{uri} reports {}", other.as_str_name())),
        Ok(Err(e)) => fail(e),
        Err(_) => fail(format!("{uri} did not answer within {timeout:?}")),
    }
}

#[cfg(test)]
mod tests {
    use super::probe_address;

    #[test]
    fn the_probe_follows_the_listen_port_on_loopback() {
        assert_eq!(probe_address(None), "127.0.0.1:50051");
        assert_eq!(probe_address(Some("")), "127.0.0.1:50051");
        assert_eq!(probe_address(Some("0.0.0.0:7000")), "127.0.0.1:7000");
        assert_eq!(probe_address(Some("[::]:7001")), "[::1]:7001");
        assert_eq!(probe_address(Some("127.0.0.1:7002")), "127.0.0.1:7002");
        assert_eq!(probe_address(Some("10.1.2.3:7003")), "10.1.2.3:7003");
    }
}
