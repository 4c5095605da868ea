//! What the server can be told ([`ServerConfig`]), and the limits and
//! access checks derived from it.

use std::net::SocketAddr;
use std::time::Duration;

use uavsim_proto::v1 as pb;

use crate::auth::{self, BearerToken, Tenant, TenantToken};
use crate::conn::ConnLimits;
use crate::http_listener::HttpLimits;
use crate::viewer::ViewerLimits;

/// The default inline budget: about 50 us of one core, what 64 3-D worlds
/// of the default settings cost a step.
pub const DEFAULT_INLINE_MAX_COST: u64 = 1024;

/// The default cap on one step: 2^26 work units, about 3 s of one core.
pub const DEFAULT_MAX_TICK_COST: u64 = 1 << 26;

/// Everything the server can be told.
#[derive(Clone, Debug)]
pub struct ServerConfig {
    /// Address to listen on (port 0 picks a free one).
    pub listen: SocketAddr,
    /// Live sessions at most.
    pub max_sessions: usize,
    /// Worlds per session at most.
    pub max_worlds_per_session: usize,
    /// A session untouched for this long is closed.
    pub session_idle_ttl: Duration,
    /// How long an agent waits for its partner in a two-agent tick.
    pub barrier_deadline: Duration,
    /// Largest request or response message in bytes.
    pub max_message_bytes: usize,
    /// How long shutdown waits for RPCs and streams to drain.
    pub shutdown_grace: Duration,
    /// Ticks of at most this many work units ([`uavsim::TickCost`]; one is
    /// about a 2-D UAV's RK4 substep, some 50 ns) run inline on the async
    /// runtime; dearer ones on the fair tick pool ([`crate::pool`]).
    pub inline_max_cost: u64,
    /// Work units one step of a session may cost at most: a session over it
    /// is refused at creation (RESOURCE_EXHAUSTED, naming the product).
    pub max_tick_cost: u64,
    /// How much lower than the server's the tick pool's threads run (nice
    /// steps, 0 to 19), so that inline ticks keep their latency beside dear ones.
    pub tick_pool_nice: i32,
    /// RPCs in flight at most across the server; beyond it requests are shed
    /// with RESOURCE_EXHAUSTED.
    pub max_concurrent_rpcs: usize,
    /// Upper bound on one RPC's time to its response headers (a unary RPC's
    /// whole time), also honouring the client's `grpc-timeout`.
    pub request_timeout: Duration,
    /// Worlds over all live sessions at most.
    pub max_total_worlds: usize,
    /// RPCs in flight at most on one connection; beyond it requests are shed
    /// with RESOURCE_EXHAUSTED.
    pub max_concurrent_rpcs_per_connection: usize,
    /// HTTP/2 streams open at most on one connection (SETTINGS_MAX_CONCURRENT_STREAMS:
    /// a client waits on its side beyond it). Bounds open StepStreams too.
    pub max_streams_per_connection: u32,
    /// A bearer token every RPC but health must carry (the unnamed tenant);
    /// `None` and no `tenants` nor `admin_token`: open.
    pub token: Option<BearerToken>,
    /// More tokens, each naming its tenant (own sessions, optional quotas).
    pub tenants: Vec<TenantToken>,
    /// A token that lists and closes every tenant's sessions.
    pub admin_token: Option<BearerToken>,
    /// Quotas of the unnamed tenant (`--token`, or every caller of an open
    /// server): sessions and worlds at most.
    pub default_quota: (Option<usize>, Option<usize>),
    /// Work units per step over the unnamed tenant's sessions at most.
    pub default_quota_cost: Option<u64>,
    /// Live connections at most.
    pub max_connections: usize,
    /// A connection must send the HTTP/2 preface within this long.
    pub handshake_timeout: Duration,
    /// A connection whose ready replies go unread this long is closed.
    pub reader_timeout: Duration,
    /// HTTP/2 PINGs go out this often; one unanswered within
    /// `keepalive_timeout` closes the connection (its agents leave).
    pub keepalive_interval: Duration,
    /// See `keepalive_interval`.
    pub keepalive_timeout: Duration,
    /// Unread reply bytes held at most per connection.
    pub reply_budget_per_connection: usize,
    /// Unread reply bytes held at most over all connections.
    pub reply_budget_total: usize,
    /// TLS (and, with a client CA, mutual TLS); `None`: plain text.
    pub tls: Option<TlsConfig>,
    /// Where to serve Prometheus metrics (`GET /metrics`); `None`: nowhere.
    pub metrics_listen: Option<SocketAddr>,
    /// Where to serve the live web viewer ([`crate::viewer`]); `None`: nowhere.
    pub viewer_listen: Option<SocketAddr>,
    /// Serve the same-host step doorbell ([`crate::doorbell`]) beside
    /// shared step results (Linux only; ignored elsewhere).
    pub doorbell: bool,
    /// Connections open at most on each of the viewer's and the metrics'
    /// listeners; more are closed at once.
    pub http_max_connections: usize,
    /// A viewer or metrics connection must send a whole request head within
    /// this long (also the wait for its next request when kept alive).
    pub http_header_timeout: Duration,
    /// A viewer or metrics connection that moves no bytes either way this
    /// long is closed (an event stream whose browser stopped reading).
    pub http_idle_timeout: Duration,
    /// Viewer event streams one tenant holds at most (of the server's
    /// [`crate::viewer::MAX_VIEWERS`]).
    pub viewer_streams_per_tenant: usize,
    /// A doorbell socket that sends no frame this long is closed (before
    /// the hello: the shorter of this and [`crate::doorbell::HELLO_TIMEOUT`]).
    pub doorbell_idle_timeout: Duration,
    /// Doorbell sockets one agent holds at most; a hello beyond it is refused.
    pub doorbell_sockets_per_agent: usize,
    /// Shared step-results regions one tenant holds at most
    /// ([`crate::shared`]); the server-wide [`crate::shared::MAX_REGIONS`]
    /// still bounds them all.
    pub max_regions_per_tenant: usize,
}

/// TLS material, PEM-encoded.
#[derive(Clone)]
pub struct TlsConfig {
    /// The server's certificate chain.
    pub cert_pem: Vec<u8>,
    /// The server's private key.
    pub key_pem: Vec<u8>,
    /// CA certificate(s) that client certificates must chain to; when set,
    /// every client must present one (mutual TLS).
    pub client_ca_pem: Option<Vec<u8>>,
}

impl std::fmt::Debug for TlsConfig {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TlsConfig")
            .field("cert_pem", &format_args!("{} bytes", self.cert_pem.len()))
            .field("key_pem", &format_args!("<redacted>"))
            .field("mutual", &self.client_ca_pem.is_some())
            .finish()
    }
}

impl Default for ServerConfig {
    fn default() -> Self {
        Self {
            listen: SocketAddr::from(([127, 0, 0, 1], 50051)),
            max_sessions: 4096,
            max_worlds_per_session: 65_536,
            session_idle_ttl: Duration::from_secs(600),
            barrier_deadline: Duration::from_secs(10),
            max_message_bytes: 64 * 1024 * 1024,
            shutdown_grace: Duration::from_secs(5),
            inline_max_cost: DEFAULT_INLINE_MAX_COST,
            max_tick_cost: DEFAULT_MAX_TICK_COST,
            tick_pool_nice: 10,
            max_concurrent_rpcs: 8192,
            request_timeout: Duration::from_secs(300),
            max_total_worlds: 1 << 20,
            max_concurrent_rpcs_per_connection: 1024,
            max_streams_per_connection: 2048,
            token: None,
            tenants: Vec::new(),
            admin_token: None,
            default_quota: (None, None),
            default_quota_cost: None,
            max_connections: ConnLimits::default().max_connections,
            handshake_timeout: ConnLimits::default().handshake_timeout,
            reader_timeout: ConnLimits::default().reader_timeout,
            keepalive_interval: Duration::from_secs(10),
            keepalive_timeout: Duration::from_secs(20),
            reply_budget_per_connection: ConnLimits::default().reply_budget_per_connection,
            reply_budget_total: ConnLimits::default().reply_budget_total,
            tls: None,
            metrics_listen: None,
            viewer_listen: None,
            doorbell: true,
            http_max_connections: HttpLimits::default().max_connections,
            http_header_timeout: HttpLimits::default().header_timeout,
            http_idle_timeout: HttpLimits::default().idle_timeout,
            viewer_streams_per_tenant: ViewerLimits::default().streams_per_tenant,
            doorbell_idle_timeout: Duration::from_secs(600),
            doorbell_sockets_per_agent: 4,
            max_regions_per_tenant: crate::shared::DEFAULT_REGIONS_PER_TENANT,
        }
    }
}

impl ServerConfig {
    /// The connection limits.
    pub fn conn_limits(&self) -> ConnLimits {
        ConnLimits {
            max_connections: self.max_connections,
            handshake_timeout: self.handshake_timeout,
            reader_timeout: self.reader_timeout,
            max_rpcs_per_connection: self.max_concurrent_rpcs_per_connection,
            reply_budget_per_connection: self.reply_budget_per_connection,
            reply_budget_total: self.reply_budget_total,
        }
    }

    /// The limits of the viewer's and the metrics' listeners.
    pub fn http_limits(&self) -> HttpLimits {
        HttpLimits {
            max_connections: self.http_max_connections,
            header_timeout: self.http_header_timeout,
            idle_timeout: self.http_idle_timeout,
        }
    }

    /// The viewer's limits.
    pub fn viewer_limits(&self) -> ViewerLimits {
        ViewerLimits {
            http: self.http_limits(),
            streams_per_tenant: self.viewer_streams_per_tenant,
        }
    }

    /// The access check: every configured token, or open.
    pub fn auth(&self) -> auth::Auth {
        let (max_sessions, max_worlds) = self.default_quota;
        let unnamed = Tenant {
            max_sessions,
            max_worlds,
            max_cost: self.default_quota_cost,
            ..Tenant::default()
        };
        let mut tokens = self.tenants.clone();
        if let Some(t) = &self.token {
            tokens.push(TenantToken {
                token: t.clone(),
                tenant: unnamed.clone(),
            });
        }
        if let Some(t) = &self.admin_token {
            tokens.push(TenantToken {
                token: t.clone(),
                tenant: Tenant {
                    name: auth::ADMIN_TENANT.into(),
                    admin: true,
                    ..Tenant::default()
                },
            });
        }
        auth::Auth::with_tenants(tokens, unnamed)
    }

    /// The limits as the protocol reports them.
    pub fn limits(&self) -> pb::Limits {
        pb::Limits {
            max_sessions: self.max_sessions as u32,
            max_worlds_per_session: self.max_worlds_per_session as u32,
            max_message_bytes: self.max_message_bytes as u64,
            barrier_deadline_ms: self.barrier_deadline.as_millis() as u64,
            session_idle_ttl_ms: self.session_idle_ttl.as_millis() as u64,
        }
    }
}
