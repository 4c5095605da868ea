//! The live web viewer behind `--viewer-listen` (off by default): a page
//! that lists the live sessions and draws one session's worlds as they
//! step, fed by server-sent events. It is read-only (GET only), served by
//! axum on the server's own runtime, and asks for the server's bearer token
//! (an `Authorization: Bearer` header, or `?token=` since a browser's
//! EventSource cannot set headers); a tenant sees its own sessions, an
//! admin every session.
//!
//! Routes: `/` the page (plain HTML and JavaScript compiled into the
//! binary), `/api/sessions` the live sessions as JSON,
//! `/api/sessions/{id}/frames` one session's frames as an event stream.
//! Frames come from the session's [`ViewTap`], which drops frames rather
//! than wait for a slow browser.
//!
//! The listener is capped as [`crate::http_listener`] caps it (connections,
//! header and idle timeouts: an event stream whose browser stopped reading
//! moves no bytes and is closed). Of the [`MAX_VIEWERS`] event-stream slots
//! one tenant holds at most [`ViewerLimits::streams_per_tenant`] (429
//! beyond it), so that one tenant cannot leave the others only 503s.

mod tap;

use std::collections::HashMap;
use std::convert::Infallible;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use axum::extract::{Path, Query, State};
use axum::http::{header, HeaderMap, StatusCode};
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{Html, IntoResponse, Response};
use axum::routing::get;
use axum::{Json, Router};
use futures_util::stream::{self, Stream};
use prometheus_client::metrics::counter::Counter;
use serde::Serialize;
use tokio::net::TcpListener;
use tokio::sync::{OwnedSemaphorePermit, Semaphore};
use tokio_util::sync::CancellationToken;

use crate::auth::{Auth, Tenant};
use crate::http_listener::{HttpLimits, HttpListener};
use crate::registry::Registry;

pub use tap::{Frame, ViewTap, WorldView, FRAME_INTERVAL, MAX_VIEW_WORLDS};

/// Event streams open at once at most; more get 503.
pub const MAX_VIEWERS: usize = 32;

/// The kernel send buffer of a viewer's connection (Linux doubles it): a
/// stuck browser holds about this much in the kernel plus the HTTP layer's
/// short write queue, and frames beyond it are dropped, not buffered.
pub const VIEWER_SEND_BUFFER: usize = 32 * 1024;

/// What bounds the viewer.
#[derive(Clone, Copy, Debug)]
pub struct ViewerLimits {
    /// Its listener's connections and timeouts.
    pub http: HttpLimits,
    /// Event streams one tenant holds at most (of [`MAX_VIEWERS`]).
    pub streams_per_tenant: usize,
}

impl Default for ViewerLimits {
    fn default() -> Self {
        Self {
            http: HttpLimits::default(),
            streams_per_tenant: 8,
        }
    }
}

/// How often a quiet event stream gets a comment (sooner under a short idle
/// timeout, so that a reading browser's stream is never idle).
const KEEP_ALIVE: Duration = Duration::from_secs(10);

/// The page, served as is.
const INDEX_HTML: &str = include_str!("index.html");

/// What the handlers share.
#[derive(Clone)]
struct Viewer {
    registry: Arc<Registry>,
    auth: Auth,
    streams: Arc<Semaphore>,
    /// Open event streams by tenant name.
    per_tenant: Arc<Mutex<HashMap<Arc<str>, usize>>>,
    streams_per_tenant: usize,
    /// Comments sent on a quiet stream this often, well within the idle timeout.
    keep_alive: Duration,
    stop: CancellationToken,
}

/// One open event stream's slots, the server's and its tenant's; given
/// back when the stream ends.
struct StreamSlot {
    _permit: OwnedSemaphorePermit,
    tenant: Arc<str>,
    per_tenant: Arc<Mutex<HashMap<Arc<str>, usize>>>,
}

impl Drop for StreamSlot {
    fn drop(&mut self) {
        let mut map = self.per_tenant.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(n) = map.get_mut(&self.tenant) {
            *n -= 1;
            if *n == 0 {
                map.remove(&self.tenant);
            }
        }
    }
}

/// One role of a listed session.
#[derive(Serialize)]
struct RoleView {
    role: String,
    /// Flown by an agent (not the baseline pilot).
    agent: bool,
    /// An agent holds it now.
    joined: bool,
}

/// One live session, as `/api/sessions` lists it.
#[derive(Serialize)]
struct SessionView {
    id: String,
    label: String,
    scenario: String,
    num_worlds: usize,
    action_repeat: u32,
    control_period: f64,
    roles: Vec<RoleView>,
    ticks: u64,
    episodes: u64,
    idle_s: f64,
}

/// Serves the viewer on `listener` under `limits` until `stop` fires; open
/// event streams end then too. `refused` counts the connections refused
/// for the listener's cap.
pub async fn serve(
    listener: TcpListener,
    registry: Arc<Registry>,
    auth: Auth,
    limits: ViewerLimits,
    refused: Counter,
    stop: CancellationToken,
) {
    let viewer = Viewer {
        registry,
        auth,
        streams: Arc::new(Semaphore::new(MAX_VIEWERS)),
        per_tenant: Arc::default(),
        streams_per_tenant: limits.streams_per_tenant.max(1),
        keep_alive: (limits.http.idle_timeout / 3).clamp(Duration::from_millis(100), KEEP_ALIVE),
        stop: stop.clone(),
    };
    let app = Router::new()
        .route("/", get(index))
        .route("/api/sessions", get(sessions))
        .route("/api/sessions/{id}/frames", get(frames))
        .with_state(viewer);
    let l = HttpListener {
        name: "viewer",
        limits: limits.http,
        refused,
        tune: |tcp| {
            let _ = tcp.set_nodelay(true);
            if let Err(e) = socket2::SockRef::from(tcp).set_send_buffer_size(VIEWER_SEND_BUFFER) {
                tracing::debug!("viewer connection: SO_SNDBUF: {e}");
            }
        },
    };
    crate::http_listener::serve(listener, app, l, stop).await;
}

async fn index() -> impl IntoResponse {
    (
        [
            (header::CACHE_CONTROL, "no-store"),
            (header::X_CONTENT_TYPE_OPTIONS, "nosniff"),
        ],
        Html(INDEX_HTML),
    )
}

/// A refusal: a status and a one-line reason, as plain text.
fn refuse(code: StatusCode, why: impl Into<String>) -> Response {
    (code, [(header::CACHE_CONTROL, "no-store")], why.into()).into_response()
}

impl Viewer {
    /// The caller's tenant from its header or `?token=`, or 401.
    #[allow(clippy::result_large_err)]
    fn tenant(
        &self,
        headers: &HeaderMap,
        query: &HashMap<String, String>,
    ) -> Result<Arc<Tenant>, Response> {
        let token = match (headers.get(header::AUTHORIZATION), query.get("token")) {
            (Some(h), _) => {
                let v = h.as_bytes();
                match v.get(..7) {
                    Some(s) if s.eq_ignore_ascii_case(b"bearer ") => Some(&v[7..]),
                    _ => {
                        return Err(refuse(
                            StatusCode::UNAUTHORIZED,
                            "authorization is not `Bearer <token>`",
                        ))
                    }
                }
            }
            (None, Some(t)) => Some(t.as_bytes()),
            (None, None) => None,
        };
        self.auth
            .tenant_of_token(token)
            .map_err(|s| refuse(StatusCode::UNAUTHORIZED, s.message().to_string()))
    }
}

impl Viewer {
    /// A stream slot for `tenant`: 429 when the tenant holds its share
    /// already, 503 when the server holds [`MAX_VIEWERS`].
    #[allow(clippy::result_large_err)]
    fn stream_slot(&self, tenant: &Tenant) -> Result<StreamSlot, Response> {
        let mut map = self.per_tenant.lock().unwrap_or_else(|e| e.into_inner());
        let held = map.get(&tenant.name).copied().unwrap_or(0);
        if held >= self.streams_per_tenant {
            return Err(refuse(
                StatusCode::TOO_MANY_REQUESTS,
                format!(
                    "this tenant holds its {} event streams already; close one",
                    self.streams_per_tenant
                ),
            ));
        }
        let Ok(permit) = Arc::clone(&self.streams).try_acquire_owned() else {
            return Err(refuse(
                StatusCode::SERVICE_UNAVAILABLE,
                format!("{MAX_VIEWERS} viewers are watching already"),
            ));
        };
        *map.entry(Arc::clone(&tenant.name)).or_insert(0) += 1;
        Ok(StreamSlot {
            _permit: permit,
            tenant: Arc::clone(&tenant.name),
            per_tenant: Arc::clone(&self.per_tenant),
        })
    }
}

async fn sessions(
    State(v): State<Viewer>,
    headers: HeaderMap,
    Query(query): Query<HashMap<String, String>>,
) -> Response {
    let tenant = match v.tenant(&headers, &query) {
        Ok(t) => t,
        Err(r) => return r,
    };
    let (page, _) = v.registry.list_page(&tenant, usize::MAX, "");
    let list: Vec<SessionView> = page
        .iter()
        .map(|s| {
            let info = s.info();
            let spec = info.spec;
            SessionView {
                id: info.id.to_string(),
                label: info.label.to_string(),
                scenario: spec.options.scenario.to_string(),
                num_worlds: spec.options.num_worlds,
                action_repeat: spec.options.action_repeat,
                control_period: spec.control_period,
                roles: spec
                    .roles
                    .iter()
                    .map(|&(role, agent)| RoleView {
                        role: role.to_string(),
                        agent,
                        joined: info.joined_roles.contains(&role),
                    })
                    .collect(),
                ticks: info.ticks,
                episodes: s.view().episodes(),
                idle_s: info.idle.as_secs_f64(),
            }
        })
        .collect();
    ([(header::CACHE_CONTROL, "no-store")], Json(list)).into_response()
}

async fn frames(
    State(v): State<Viewer>,
    Path(id): Path<String>,
    headers: HeaderMap,
    Query(query): Query<HashMap<String, String>>,
) -> Response {
    let tenant = match v.tenant(&headers, &query) {
        Ok(t) => t,
        Err(r) => return r,
    };
    // Another tenant's session is as unknown as a missing one.
    let session = match v.registry.get(&id) {
        Ok(s) if !s.is_closed() && (tenant.admin || *s.ownership().tenant == *tenant.name) => s,
        _ => return refuse(StatusCode::NOT_FOUND, format!("no live session {id}")),
    };
    let slot = match v.stream_slot(&tenant) {
        Ok(s) => s,
        Err(r) => return r,
    };
    let rx = session.view().subscribe();
    // Only the receiver is kept: a closed session's tap says so and ends the stream.
    drop(session);
    Sse::new(frame_events(rx, v.stop.clone(), slot))
        .keep_alive(KeepAlive::new().interval(v.keep_alive))
        .into_response()
}

/// The events of `rx`: one per frame that the client is ready for, the
/// frames published meanwhile skipped. Ends after the closing frame, when
/// the session is gone, or at shutdown.
fn frame_events(
    rx: tokio::sync::watch::Receiver<tap::Latest>,
    stop: CancellationToken,
    slot: StreamSlot,
) -> impl Stream<Item = Result<Event, Infallible>> {
    stream::unfold(
        (rx, stop, slot, false),
        |(mut rx, stop, slot, done)| async move {
            if done {
                return None;
            }
            loop {
                tokio::select! {
                    _ = stop.cancelled() => return None,
                    changed = rx.changed() => changed.ok()?,
                }
                let Some(frame) = rx.borrow_and_update().clone() else {
                    continue;
                };
                let event = match Event::default().json_data(&*frame) {
                    Ok(e) => e,
                    Err(e) => {
                        tracing::error!("viewer frame: {e}");
                        return None;
                    }
                };
                let closed = frame.closed;
                return Some((Ok(event), (rx, stop, slot, closed)));
            }
        },
    )
}
