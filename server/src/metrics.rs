//! Prometheus metrics: what the server counts, the tower layer that counts
//! the status code of every failed RPC, and the HTTP/1.1 endpoint
//! (`GET` or `HEAD /metrics`, axum on a capped listener) behind
//! `--metrics-listen`. A scrape whose
//! `Accept` names `application/openmetrics-text` gets OpenMetrics; any other
//! gets the Prometheus text format 0.0.4, which older parsers (Python's
//! `prometheus_client`, say) read without mis-typing the counters.
//!
//! | metric | type | what |
//! | --- | --- | --- |
//! | `uavsim_sessions` | gauge | live sessions |
//! | `uavsim_worlds` | gauge | worlds over all live sessions |
//! | `uavsim_sessions_created_total` | counter | sessions created |
//! | `uavsim_sessions_reaped_total` | counter | sessions closed for being idle |
//! | `uavsim_steps_total` | counter | world-steps (a step tick of N worlds adds N): `rate()` is steps/s |
//! | `uavsim_ticks_total{kind}` | counter | completed step / reset ticks |
//! | `uavsim_step_duration_seconds` | histogram | one Step (unary or on a stream), validation to reply, barrier wait included |
//! | `uavsim_errors_total{code}` | counter | failed RPCs and rejected stream requests by gRPC code |
//! | `uavsim_connections_refused_total{listener}` | counter | connections closed at once for a listener's cap (`grpc`, `viewer`, `metrics`, `doorbell`) |
//!
//! Requests shed by the per-connection limit are answered by tonic outside
//! the layers and are not in `uavsim_errors_total`; those shed by the
//! server-wide limit are (`RESOURCE_EXHAUSTED`).

use std::future::Future;
use std::net::SocketAddr;
use std::pin::Pin;
use std::sync::Arc;
use std::task::{Context, Poll};

use axum::extract::State;
use axum::http::{header, HeaderMap, Method, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::Router;
use prometheus_client::metrics::counter::Counter;
use prometheus_client::metrics::family::Family;
use prometheus_client::metrics::gauge::Gauge;
use prometheus_client::metrics::histogram::{exponential_buckets, Histogram};
use tokio::net::TcpListener;
use tokio_util::sync::CancellationToken;
use tonic::codegen::http;
use tonic::Code;

use crate::http_listener::{HttpLimits, HttpListener};

type Label = [(&'static str, &'static str); 1];

/// What the gauges read at each scrape: implemented by the session
/// registry (this module knows no registry, so it depends on nothing of the
/// server's).
pub trait Load: Send + Sync {
    /// Live sessions.
    fn sessions(&self) -> usize;
    /// Worlds over all live sessions.
    fn worlds(&self) -> usize;
}

/// The server's metrics (cheap to share through an `Arc`).
pub struct Metrics {
    registry: prometheus_client::registry::Registry,
    sessions: Gauge,
    worlds: Gauge,
    /// Sessions created.
    pub sessions_created: Counter,
    /// Sessions closed for being idle.
    pub sessions_reaped: Counter,
    /// World-steps.
    pub steps: Counter,
    ticks: Family<Label, Counter>,
    /// Duration of one Step RPC or stream step, seconds.
    pub step_seconds: Histogram,
    errors: Family<Label, Counter>,
    connections_refused: Family<Label, Counter>,
}

impl std::fmt::Debug for Metrics {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Metrics").finish_non_exhaustive()
    }
}

impl Default for Metrics {
    fn default() -> Self {
        Self::new()
    }
}

/// The canonical upper-case name of a gRPC code (`INVALID_ARGUMENT`, ...).
pub fn code_name(code: Code) -> &'static str {
    match code {
        Code::Ok => "OK",
        Code::Cancelled => "CANCELLED",
        Code::Unknown => "UNKNOWN",
        Code::InvalidArgument => "INVALID_ARGUMENT",
        Code::DeadlineExceeded => "DEADLINE_EXCEEDED",
        Code::NotFound => "NOT_FOUND",
        Code::AlreadyExists => "ALREADY_EXISTS",
        Code::PermissionDenied => "PERMISSION_DENIED",
        Code::ResourceExhausted => "RESOURCE_EXHAUSTED",
        Code::FailedPrecondition => "FAILED_PRECONDITION",
        Code::Aborted => "ABORTED",
        Code::OutOfRange => "OUT_OF_RANGE",
        Code::Unimplemented => "UNIMPLEMENTED",
        Code::Internal => "INTERNAL",
        Code::Unavailable => "UNAVAILABLE",
        Code::DataLoss => "DATA_LOSS",
        Code::Unauthenticated => "UNAUTHENTICATED",
    }
}

impl Metrics {
    /// Fresh metrics, all zero.
    pub fn new() -> Self {
        let mut registry = prometheus_client::registry::Registry::with_prefix("uavsim");
        let m = Self {
            registry: Default::default(),
            sessions: Gauge::default(),
            worlds: Gauge::default(),
            sessions_created: Counter::default(),
            sessions_reaped: Counter::default(),
            steps: Counter::default(),
            ticks: Family::default(),
            step_seconds: Histogram::new(exponential_buckets(10e-6, 2.0, 20)),
            errors: Family::default(),
            connections_refused: Family::default(),
        };
        registry.register("sessions", "Live sessions", m.sessions.clone());
        registry.register("worlds", "Worlds over all live sessions", m.worlds.clone());
        registry.register(
            "sessions_created",
            "Sessions created",
            m.sessions_created.clone(),
        );
        registry.register(
            "sessions_reaped",
            "Sessions closed by the server for being idle",
            m.sessions_reaped.clone(),
        );
        registry.register(
            "steps",
            "World-steps (a step tick of N worlds adds N)",
            m.steps.clone(),
        );
        registry.register(
            "ticks",
            "Completed ticks by kind (step, reset)",
            m.ticks.clone(),
        );
        registry.register(
            "step_duration_seconds",
            "One Step RPC or stream step, from validation to reply (barrier wait included)",
            m.step_seconds.clone(),
        );
        registry.register(
            "errors",
            "Failed RPCs and rejected stream requests by gRPC status code",
            m.errors.clone(),
        );
        registry.register(
            "connections_refused",
            "Connections closed at once for a listener's cap, by listener",
            m.connections_refused.clone(),
        );
        Self { registry, ..m }
    }

    /// Counts one completed tick of `kind` ("step" or "reset").
    pub fn tick(&self, kind: &'static str) {
        self.ticks.get_or_create(&[("kind", kind)]).inc();
    }

    /// Counts one error with `code`.
    pub fn error(&self, code: Code) {
        if code != Code::Ok {
            self.errors
                .get_or_create(&[("code", code_name(code))])
                .inc();
        }
    }

    /// The errors counted so far with `code`.
    pub fn errors_with(&self, code: Code) -> u64 {
        self.errors
            .get_or_create(&[("code", code_name(code))])
            .get()
    }

    /// The counter of connections `listener` refused for its cap (shared:
    /// increment the returned handle).
    pub fn refused_connections(&self, listener: &'static str) -> Counter {
        self.connections_refused
            .get_or_create(&[("listener", listener)])
            .clone()
    }

    /// The OpenMetrics text of every metric, with the gauges read from `load` now.
    pub fn render(&self, load: &dyn Load) -> String {
        self.sessions.set(load.sessions() as i64);
        self.worlds.set(load.worlds() as i64);
        let mut out = String::new();
        prometheus_client::encoding::text::encode(&mut out, &self.registry)
            .expect("writing to a String cannot fail");
        out
    }
}

/// A tower layer counting the gRPC status of every failed RPC: the
/// `grpc-status` of trailers-only responses (every unary error, the
/// interceptor's UNAUTHENTICATED, decoding errors) and RESOURCE_EXHAUSTED
/// for requests the inner load-shed layer refused.
#[derive(Clone, Debug)]
pub struct StatusCountLayer(pub Arc<Metrics>);

impl<S> tower::Layer<S> for StatusCountLayer {
    type Service = StatusCount<S>;
    fn layer(&self, inner: S) -> StatusCount<S> {
        StatusCount {
            inner,
            metrics: Arc::clone(&self.0),
        }
    }
}

/// The service of [`StatusCountLayer`].
#[derive(Clone, Debug)]
pub struct StatusCount<S> {
    inner: S,
    metrics: Arc<Metrics>,
}

type BoxError = Box<dyn std::error::Error + Send + Sync>;

impl<S, ReqB, ResB> tower::Service<http::Request<ReqB>> for StatusCount<S>
where
    S: tower::Service<http::Request<ReqB>, Response = http::Response<ResB>>,
    S::Error: Into<BoxError>,
{
    type Response = http::Response<ResB>;
    type Error = BoxError;
    type Future = StatusCountFuture<S::Future>;

    fn poll_ready(&mut self, cx: &mut Context<'_>) -> Poll<Result<(), BoxError>> {
        self.inner.poll_ready(cx).map_err(Into::into)
    }

    fn call(&mut self, req: http::Request<ReqB>) -> Self::Future {
        StatusCountFuture {
            inner: self.inner.call(req),
            metrics: Arc::clone(&self.metrics),
        }
    }
}

pin_project_lite::pin_project! {
    /// The response future of [`StatusCount`]: counts the status when the
    /// inner future resolves. A named future rather than a boxed one, so the
    /// middleware costs no heap allocation per request.
    pub struct StatusCountFuture<F> {
        #[pin]
        inner: F,
        metrics: Arc<Metrics>,
    }
}

impl<F, ResB, E> Future for StatusCountFuture<F>
where
    F: Future<Output = Result<http::Response<ResB>, E>>,
    E: Into<BoxError>,
{
    type Output = Result<http::Response<ResB>, BoxError>;

    fn poll(self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<Self::Output> {
        let this = self.project();
        let result = std::task::ready!(this.inner.poll(cx));
        Poll::Ready(match result {
            Ok(resp) => {
                // Trailers-only responses (errors) carry the status in the headers.
                if let Some(code) = resp
                    .headers()
                    .get("grpc-status")
                    .and_then(|v| v.to_str().ok())
                    .and_then(|v| v.parse::<i32>().ok())
                {
                    this.metrics.error(Code::from_i32(code));
                }
                Ok(resp)
            }
            Err(e) => {
                let e: BoxError = e.into();
                if e.is::<tower::load_shed::error::Overloaded>() {
                    this.metrics.error(Code::ResourceExhausted);
                }
                Err(e)
            }
        })
    }
}

/// What the metrics router's handler reads.
#[derive(Clone)]
struct Scrape {
    metrics: Arc<Metrics>,
    registry: Arc<dyn Load>,
}

/// Serves `GET /metrics` (and `HEAD`) on `listener`, capped as
/// [`crate::http_listener`] caps it, until `stop` fires; another path gets
/// 404, another method 405.
pub async fn serve(
    listener: TcpListener,
    metrics: Arc<Metrics>,
    registry: Arc<dyn Load>,
    limits: HttpLimits,
    stop: CancellationToken,
) {
    let refused = metrics.refused_connections("metrics");
    let app = Router::new()
        .route("/metrics", get(scrape))
        .fallback(not_here)
        .with_state(Scrape { metrics, registry });
    let l = HttpListener {
        name: "metrics",
        limits,
        refused,
        tune: |tcp| {
            let _ = tcp.set_nodelay(true);
        },
    };
    crate::http_listener::serve(listener, app, l, stop).await;
}

async fn scrape(State(s): State<Scrape>, headers: HeaderMap) -> Response {
    let open = s.metrics.render(s.registry.as_ref());
    let accept = headers.get(header::ACCEPT).and_then(|v| v.to_str().ok());
    let (ctype, body) = if wants_openmetrics(accept) {
        (
            "application/openmetrics-text; version=1.0.0; charset=utf-8",
            open,
        )
    } else {
        (
            "text/plain; version=0.0.4; charset=utf-8",
            prometheus_text(&open),
        )
    };
    ([(header::CONTENT_TYPE, ctype)], body).into_response()
}

async fn not_here(method: Method) -> Response {
    if method == Method::GET || method == Method::HEAD {
        (StatusCode::NOT_FOUND, "try /metrics\n").into_response()
    } else {
        (
            StatusCode::METHOD_NOT_ALLOWED,
            "only GET or HEAD /metrics\n",
        )
            .into_response()
    }
}

/// Whether an `Accept` header asks for OpenMetrics (Prometheus itself does;
/// curl and most older clients do not).
fn wants_openmetrics(accept: Option<&str>) -> bool {
    accept.is_some_and(|a| {
        a.split(',').any(|m| {
            m.split(';').next().is_some_and(|t| {
                t.trim()
                    .eq_ignore_ascii_case("application/openmetrics-text")
            })
        })
    })
}

/// The Prometheus text format 0.0.4 of an OpenMetrics exposition: a counter's
/// HELP and TYPE lines name its `_total` samples (OpenMetrics names the family
/// without the suffix), and the `# UNIT` and `# EOF` lines, which 0.0.4 lacks,
/// go.
fn prometheus_text(open: &str) -> String {
    let counters: std::collections::HashSet<&str> = open
        .lines()
        .filter_map(|l| l.strip_prefix("# TYPE "))
        .filter_map(|r| r.strip_suffix(" counter"))
        .collect();
    let mut out = String::with_capacity(open.len());
    for line in open.lines() {
        if line.starts_with("# EOF") || line.starts_with("# UNIT ") {
            continue;
        }
        let meta = ["# HELP ", "# TYPE "]
            .into_iter()
            .find_map(|p| line.strip_prefix(p).map(|rest| (p, rest)));
        if let Some((prefix, rest)) = meta {
            let (name, tail) = rest.split_once(' ').unwrap_or((rest, ""));
            if counters.contains(name) && !name.ends_with("_total") {
                out.push_str(&format!("{prefix}{name}_total {tail}\n"));
                continue;
            }
        }
        out.push_str(line);
        out.push('\n');
    }
    out
}

/// Binds the metrics endpoint (so that the caller learns its port at once).
pub async fn bind(addr: SocketAddr) -> std::io::Result<TcpListener> {
    TcpListener::bind(addr).await
}
