//! gRPC's health service, `grpc.health.v1`: Check, Watch and List (gRPC
//! proposal A90). One status per service name, `""` standing for the whole
//! server. tonic-health has no List, hence this small implementation.

use std::collections::BTreeMap;
use std::pin::Pin;
use std::sync::{Arc, Mutex, MutexGuard};

use futures_util::stream::Stream;
use tokio::sync::watch;
use tokio_util::sync::CancellationToken;
use tonic::{Request, Response, Status};
use uavsim_proto::health::health_check_response::ServingStatus;
use uavsim_proto::health::health_server::{Health, HealthServer};
use uavsim_proto::health::{
    HealthCheckRequest, HealthCheckResponse, HealthListRequest, HealthListResponse,
};

/// A service's status; `None` while only a Watch has named it (it is then
/// SERVICE_UNKNOWN to Watch, and absent from Check and List).
type Slot = watch::Sender<Option<ServingStatus>>;

/// Sets the statuses the health service reports. Clones share them.
#[derive(Clone, Debug, Default)]
pub struct HealthReporter {
    services: Arc<Mutex<BTreeMap<String, Slot>>>,
    /// Cancelled at shutdown: every Watch sends its last status and ends,
    /// so that open watches do not hold the graceful shutdown up.
    closing: CancellationToken,
}

impl HealthReporter {
    /// A reporter that knows no service yet.
    pub fn new() -> Self {
        Self::default()
    }

    fn lock(&self) -> MutexGuard<'_, BTreeMap<String, Slot>> {
        // A panic elsewhere cannot leave the map inconsistent: each entry is set whole.
        self.services.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Sets `service`'s status (`""`: the server as a whole) and tells its watchers.
    pub fn set(&self, service: &str, status: ServingStatus) {
        let mut map = self.lock();
        match map.get(service) {
            Some(slot) => {
                slot.send_replace(Some(status));
            }
            None => {
                map.insert(service.to_string(), watch::channel(Some(status)).0);
            }
        }
    }

    /// Every known service NOT_SERVING, then every Watch ends after saying so.
    pub fn shut_down(&self) {
        for slot in self.lock().values() {
            if slot.borrow().is_some() {
                slot.send_replace(Some(ServingStatus::NotServing));
            }
        }
        self.closing.cancel();
    }

    /// `service`'s status, if it is known.
    pub fn status(&self, service: &str) -> Option<ServingStatus> {
        self.lock().get(service).and_then(|s| *s.borrow())
    }

    fn subscribe(&self, service: &str) -> watch::Receiver<Option<ServingStatus>> {
        self.lock()
            .entry(service.to_string())
            .or_insert_with(|| watch::channel(None).0)
            .subscribe()
    }

    /// The tonic service answering for these statuses.
    pub fn service(&self) -> HealthServer<HealthService> {
        HealthServer::new(HealthService {
            reporter: self.clone(),
        })
    }
}

/// The `grpc.health.v1.Health` implementation over a [`HealthReporter`].
#[derive(Debug)]
pub struct HealthService {
    reporter: HealthReporter,
}

fn response(status: Option<ServingStatus>) -> HealthCheckResponse {
    HealthCheckResponse {
        status: status.unwrap_or(ServingStatus::ServiceUnknown) as i32,
    }
}

/// What a Watch stream carries.
type WatchStream = Pin<Box<dyn Stream<Item = Result<HealthCheckResponse, Status>> + Send>>;

/// The state of one Watch between two messages.
struct Watching {
    rx: watch::Receiver<Option<ServingStatus>>,
    closing: CancellationToken,
    last: Option<Option<ServingStatus>>,
    ending: bool,
}

#[tonic::async_trait]
impl Health for HealthService {
    async fn check(
        &self,
        request: Request<HealthCheckRequest>,
    ) -> Result<Response<HealthCheckResponse>, Status> {
        let service = &request.get_ref().service;
        match self.reporter.status(service) {
            Some(s) => Ok(Response::new(response(Some(s)))),
            None => Err(Status::not_found(format!(
                "the server reports no health for service {service:?}"
            ))),
        }
    }

    async fn list(
        &self,
        _request: Request<HealthListRequest>,
    ) -> Result<Response<HealthListResponse>, Status> {
        let statuses = self
            .reporter
            .lock()
            .iter()
            .filter_map(|(name, slot)| slot.borrow().map(|s| (name.clone(), response(Some(s)))))
            .collect();
        Ok(Response::new(HealthListResponse { statuses }))
    }

    type WatchStream = WatchStream;

    async fn watch(
        &self,
        request: Request<HealthCheckRequest>,
    ) -> Result<Response<Self::WatchStream>, Status> {
        let state = Watching {
            rx: self.reporter.subscribe(&request.get_ref().service),
            closing: self.reporter.closing.clone(),
            last: None,
            ending: false,
        };
        let stream = futures_util::stream::unfold(state, |mut st| async move {
            loop {
                if st.last.is_some() {
                    if st.ending {
                        return None;
                    }
                    tokio::select! {
                        changed = st.rx.changed() => if changed.is_err() { return None },
                        _ = st.closing.cancelled() => st.ending = true,
                    }
                }
                let now = *st.rx.borrow_and_update();
                // Only changes are sent; at shutdown the last status goes out once.
                if st.last == Some(now) {
                    continue;
                }
                st.last = Some(now);
                return Some((Ok(response(now)), st));
            }
        });
        Ok(Response::new(Box::pin(stream)))
    }
}
