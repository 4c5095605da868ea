//! # uavsim-server: the uavsim gRPC server
//!
//! Hosts many concurrent sessions of N batched worlds ([`uavsim::Batch`])
//! behind the `uavsim.v1.Simulator` service (see `proto/uavsim/v1/uavsim.proto`),
//! plus gRPC health (`grpc.health.v1`) and reflection (v1 and v1alpha).
//!
//! ```no_run
//! # async fn demo() -> std::io::Result<()> {
//! use uavsim_server::{Server, ServerConfig};
//! let server = Server::start(ServerConfig {
//!     listen: "127.0.0.1:0".parse().unwrap(),
//!     ..ServerConfig::default()
//! })
//! .await?;
//! println!("listening on {}", server.local_addr());
//! server.shutdown().await;
//! # Ok(()) }
//! ```
//!
//! Status codes (mapped in [`error`] only): INVALID_ARGUMENT for malformed
//! requests (naming the field), NOT_FOUND for unknown sessions and agents,
//! ALREADY_EXISTS for a taken role, FAILED_PRECONDITION for requests that are
//! valid but not now, RESOURCE_EXHAUSTED for caps, DEADLINE_EXCEEDED for a
//! barrier wait that timed out, ABORTED for an abandoned tick, UNAVAILABLE
//! while shutting down, UNAUTHENTICATED without the configured bearer token.
//!
//! Access control and limits: an optional bearer token
//! ([`ServerConfig::token`], checked by [`auth::Auth`] on every service but
//! health), TLS or mutual TLS ([`ServerConfig::tls`], rustls/ring), caps on
//! sessions, worlds per session, worlds overall and message sizes, and
//! in-flight RPCs per connection and server-wide beyond which requests are
//! shed with RESOURCE_EXHAUSTED rather than queued. Prometheus metrics
//! ([`metrics`]) on [`ServerConfig::metrics_listen`], and a read-only web
//! viewer of the live sessions ([`viewer`]) on [`ServerConfig::viewer_listen`].
#![warn(missing_docs)]

pub mod admission;
pub mod auth;
pub mod chores;
pub mod config;
pub mod conn;
pub mod convert;
pub mod doorbell;
pub mod edge;
pub mod error;
#[doc(hidden)]
pub mod harness;
pub mod health;
pub mod http_conns;
pub mod http_listener;
pub mod ids;
pub mod log_every;
pub mod metrics;
pub mod pool;
pub mod registry;
pub mod reply;
pub mod service;
pub mod session;
pub mod shared;
pub mod stream;
pub mod viewer;

use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;

use tokio::net::TcpListener;
use tokio::task::JoinHandle;
use tokio_util::sync::CancellationToken;
use tonic::service::interceptor::InterceptedService;
use tonic::transport::{Certificate, Identity, ServerTlsConfig};
use tower::ServiceBuilder;
use uavsim_proto::health::health_check_response::ServingStatus;
use uavsim_proto::v1 as pb;
use uavsim_proto::v1::simulator_server::SimulatorServer;

/// The simulator's full gRPC service name, as health checks name it.
pub const SIMULATOR_SERVICE: &str = "uavsim.v1.Simulator";

pub use auth::{BearerToken, Tenant, TenantToken};
pub use config::{ServerConfig, TlsConfig};
pub use conn::ConnLimits;
pub use error::Error;
pub use metrics::Metrics;
pub use registry::{Registry, RegistryLimits};
pub use service::SimulatorService;
pub use session::{Session, SessionOptions};

/// Triggers a running server's graceful shutdown; cheap to clone.
#[derive(Clone, Debug)]
pub struct ShutdownHandle(CancellationToken);

impl ShutdownHandle {
    /// Starts the graceful shutdown (health NOT_SERVING, streams end, RPCs drain).
    pub fn shutdown(&self) {
        self.0.cancel();
    }
}

/// A running server.
#[derive(Debug)]
pub struct Server {
    addr: SocketAddr,
    metrics_addr: Option<SocketAddr>,
    viewer_addr: Option<SocketAddr>,
    metrics: Arc<Metrics>,
    connections: Arc<conn::Connections>,
    shutdown: CancellationToken,
    registry: Arc<Registry>,
    task: JoinHandle<()>,
}

impl Server {
    /// Binds `config.listen` and starts serving on the current tokio runtime.
    pub async fn start(config: ServerConfig) -> std::io::Result<Server> {
        let mut builder = tonic::transport::Server::builder();
        if let Some(tls) = &config.tls {
            let mut t = ServerTlsConfig::new()
                .identity(Identity::from_pem(&tls.cert_pem, &tls.key_pem))
                .timeout(Duration::from_secs(10));
            if let Some(ca) = &tls.client_ca_pem {
                t = t.client_ca_root(Certificate::from_pem(ca));
            }
            builder = builder.tls_config(t).map_err(|e| {
                std::io::Error::new(
                    std::io::ErrorKind::InvalidInput,
                    format!("TLS configuration: {e}"),
                )
            })?;
        }
        // Before any tick: the pool's threads take their priority as they start.
        pool::init_global(config.tick_pool_nice.clamp(0, 19));
        let listener = TcpListener::bind(config.listen).await?;
        let addr = listener.local_addr()?;
        let metrics = Arc::new(Metrics::new());
        let registry = Arc::new(Registry::with_metrics(
            RegistryLimits {
                max_sessions: config.max_sessions,
                max_worlds_per_session: config.max_worlds_per_session,
                max_total_worlds: config.max_total_worlds,
                max_message_bytes: config.max_message_bytes,
                max_tick_cost: config.max_tick_cost,
                session: SessionOptions {
                    barrier_deadline: config.barrier_deadline,
                    inline_max_cost: config.inline_max_cost,
                },
            },
            Some(Arc::clone(&metrics)),
        ));
        let shutdown = CancellationToken::new();
        let streams_end = CancellationToken::new();
        let (metrics_listener, metrics_addr) = chores::bind_optional(config.metrics_listen).await?;
        let (viewer_listener, viewer_addr) = chores::bind_optional(config.viewer_listen).await?;
        let doorbell = if config.doorbell && cfg!(target_os = "linux") {
            doorbell::bind()
                .inspect_err(|e| tracing::warn!("no step doorbell: {e}"))
                .ok()
        } else {
            None
        };
        let svc =
            SimulatorService::new(Arc::clone(&registry), config.limits(), streams_end.clone())
                .with_metrics(Some(Arc::clone(&metrics)))
                .with_doorbell(doorbell.as_ref().map(|(_, address)| address.clone()))
                .with_regions_per_tenant(config.max_regions_per_tenant);
        if let Some((listener, _)) = doorbell {
            let limits = doorbell::DoorbellLimits {
                max_message_bytes: config.max_message_bytes,
                request_timeout: config.request_timeout,
                reader_timeout: config.reader_timeout,
                idle_timeout: config.doorbell_idle_timeout,
                sockets_per_agent: config.doorbell_sockets_per_agent,
            };
            let (svc, registry) = (svc.clone(), Arc::clone(&registry));
            tokio::spawn(doorbell::serve(
                listener,
                svc,
                registry,
                limits,
                metrics.refused_connections("doorbell"),
                shutdown.clone(),
            ));
        }
        let auth = config.auth();
        if let Some(listener) = viewer_listener {
            tokio::spawn(viewer::serve(
                listener,
                Arc::clone(&registry),
                auth.clone(),
                config.viewer_limits(),
                metrics.refused_connections("viewer"),
                shutdown.clone(),
            ));
        }
        let sim = InterceptedService::new(
            SimulatorServer::new(svc)
                .max_decoding_message_size(config.max_message_bytes)
                .max_encoding_message_size(config.max_message_bytes),
            auth.clone(),
        );

        let health = health::HealthReporter::new();
        health.set("", ServingStatus::Serving);
        health.set(SIMULATOR_SERVICE, ServingStatus::Serving);
        let health_svc = health.service();
        let reflection = || {
            tonic_reflection::server::Builder::configure()
                .register_encoded_file_descriptor_set(pb::FILE_DESCRIPTOR_SET)
                .register_encoded_file_descriptor_set(uavsim_proto::health::FILE_DESCRIPTOR_SET)
        };
        let reflection_v1 = reflection().build_v1().map_err(std::io::Error::other)?;
        let reflection_v1alpha = reflection()
            .build_v1alpha()
            .map_err(std::io::Error::other)?;

        // Outermost first: count every status, then admit (or refuse at once).
        let layers = ServiceBuilder::new()
            .layer(metrics::StatusCountLayer(Arc::clone(&metrics)))
            .layer(admission::AdmissionLayer::new(
                config.max_concurrent_rpcs,
                config.request_timeout,
            ))
            .into_inner();
        let connections = conn::Connections::new(config.conn_limits());
        // The request timeout (and each call's grpc-timeout) is enforced by
        // the admission layer, which answers it with a reason.
        let router = builder
            .max_concurrent_streams(Some(config.max_streams_per_connection.max(1)))
            .http2_keepalive_interval(Some(config.keepalive_interval))
            .http2_keepalive_timeout(Some(config.keepalive_timeout))
            .layer(layers)
            .add_service(health_svc)
            .add_service(InterceptedService::new(reflection_v1, auth.clone()))
            .add_service(InterceptedService::new(reflection_v1alpha, auth))
            .add_service(sim);

        if let Some(listener) = metrics_listener {
            tokio::spawn(metrics::serve(
                listener,
                Arc::clone(&metrics),
                Arc::clone(&registry) as Arc<dyn metrics::Load>,
                config.http_limits(),
                shutdown.clone(),
            ));
        }

        // Idle-session reaping.
        let reaper = {
            let registry = Arc::clone(&registry);
            let ttl = config.session_idle_ttl;
            let period = (ttl / 4).clamp(Duration::from_millis(50), Duration::from_secs(5));
            chores::every(period, shutdown.clone(), move || {
                for id in registry.reap_idle(ttl) {
                    tracing::info!(session_id = %id, "closed idle session");
                }
            })
        };
        // Closes connections whose replies go unread (memory comes back).
        let sweeper = {
            let connections = Arc::clone(&connections);
            let period = (config.reader_timeout / 4)
                .clamp(Duration::from_millis(50), Duration::from_secs(1));
            chores::every(period, shutdown.clone(), move || {
                connections.close_stalled();
            })
        };

        let signal = {
            let shutdown = shutdown.clone();
            let registry = Arc::clone(&registry);
            async move {
                shutdown.cancelled().await;
                tracing::info!("shutting down");
                health.shut_down();
                streams_end.cancel();
                registry.close_all("was closed: the server is shutting down");
            }
        };
        let grace = config.shutdown_grace;
        let stop = shutdown.clone();
        let accepted = Arc::clone(&connections);
        let grpc_refused = metrics.refused_connections("grpc");
        let task = tokio::spawn(async move {
            let serve = router.serve_with_incoming_shutdown(
                conn::incoming(listener, Arc::clone(&accepted)).counting(grpc_refused),
                signal,
            );
            let bounded = async {
                stop.cancelled().await;
                tokio::time::sleep(grace).await;
            };
            tokio::select! {
                r = serve => {
                    if let Err(e) = r {
                        tracing::error!("server error: {e}");
                    }
                }
                _ = bounded => tracing::warn!("shutdown grace of {grace:?} expired; dropping open connections"),
            }
            reaper.abort();
            sweeper.abort();
            tracing::info!("server stopped");
        });
        Ok(Server {
            addr,
            metrics_addr,
            viewer_addr,
            metrics,
            connections,
            shutdown,
            registry,
            task,
        })
    }

    /// The address the server is bound to.
    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }

    /// The address of the metrics endpoint, when one was asked for.
    pub fn metrics_addr(&self) -> Option<SocketAddr> {
        self.metrics_addr
    }

    /// The address of the web viewer, when one was asked for.
    pub fn viewer_addr(&self) -> Option<SocketAddr> {
        self.viewer_addr
    }

    /// The server's metrics.
    pub fn metrics(&self) -> &Arc<Metrics> {
        &self.metrics
    }

    /// The live connections and the reply bytes held for them.
    pub fn connections(&self) -> &Arc<conn::Connections> {
        &self.connections
    }

    /// The registry of live sessions.
    pub fn registry(&self) -> &Arc<Registry> {
        &self.registry
    }

    /// A handle that triggers the graceful shutdown.
    pub fn shutdown_handle(&self) -> ShutdownHandle {
        ShutdownHandle(self.shutdown.clone())
    }

    /// Shuts down gracefully and waits (at most the grace period) until done.
    pub async fn shutdown(self) {
        self.shutdown.cancel();
        self.wait().await;
    }

    /// Waits until the server has stopped (after a shutdown was triggered).
    pub async fn wait(self) {
        let _ = self.task.await;
    }
}
