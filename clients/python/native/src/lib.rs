//! `uavsim_native`: the uavsim Python client's native transport.
//!
//! grpcio's synchronous stack spends about half a millisecond of CPU per call
//! on the 2-core machines this project is measured on (its Python layer, its
//! C core and their thread hand-offs), which bounds a one-world Python step
//! far above what the server needs. This module makes the same calls with
//! tonic: unary calls block the calling Python thread (GIL released) on the
//! call's future, and `StepStream` gets a send/receive pair with no Python
//! thread in between.
//!
//! Unary calls run on a current-thread tokio runtime that the calling thread
//! drives itself: the call, tonic's buffer worker and the connection task all
//! run on the caller, so a call costs no hand-off between threads (each one
//! wakes a sleeping CPU on a VM). A keeper thread drives that runtime only
//! while no call is in flight, twice a second, so that an idle client still
//! answers the server's keepalive PINGs. Streams, which must write while
//! Python computes, get a second connection served by a one-worker runtime.
//!
//! It moves bytes only: Python serializes the requests with the generated
//! protobuf classes and parses the replies the same way, so both transports
//! share every message definition and all decoding.
//!
//! It also exposes the sim's baseline pilot and Bezier curve (`world`).
//!
//! A channel or stream belongs to the process that opened it: in a forked
//! child (multiprocessing's default start method) its threads do not exist
//! and its sockets are the parent's, so every call there raises
//! RuntimeError at once instead of hanging, and dropping it there leaks it
//! rather than touching the parent's connection.
//!
//! Failures raise [`RpcFailure`] with the gRPC status code, message and reason; a
//! call cut off by a broken connection is UNAVAILABLE, as the Rust client
//! reports it.

use std::str::FromStr;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use bytes::{Buf, BufMut, Bytes};
use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyBytes;
use tokio::sync::mpsc;
use tokio_stream::wrappers::UnboundedReceiverStream;
use tonic::codec::{Codec, DecodeBuf, Decoder, EncodeBuf, Encoder};
use tonic::metadata::{AsciiMetadataValue, MetadataKey};
use tonic::transport::{Channel as TonicChannel, Endpoint};
use tonic::Status;

mod stream;
mod world;

use stream::Stream;

create_exception!(
    uavsim_native,
    RpcFailure,
    PyException,
    "A failed call: args are (code, message), code a gRPC status code number."
);

/// The process that made a [`Channel`] or [`Stream`].
#[derive(Clone, Copy, Debug)]
pub(crate) struct Owner(u32);

impl Owner {
    /// This process.
    fn here() -> Self {
        Self(std::process::id())
    }

    /// True in the process that made it (false in a forked child).
    pub(crate) fn is_here(self) -> bool {
        std::process::id() == self.0
    }

    /// RuntimeError in a forked child, which must open its own connection.
    pub(crate) fn check(self, what: &str) -> PyResult<()> {
        if self.is_here() {
            return Ok(());
        }
        Err(PyRuntimeError::new_err(format!(
            "this uavsim_native {what} was opened in process {}, and this process ({}) is a fork of it: \
             its connection and threads belong to the parent; open a new uavsim.Client in this process",
            self.0,
            std::process::id()
        )))
    }
}

/// Leaks what `slot` holds, for a forked child, where dropping it would
/// wake or wait for the parent's threads.
pub(crate) fn leak<T>(slot: &mut Mutex<Option<T>>) {
    std::mem::forget(slot.get_mut().unwrap_or_else(|e| e.into_inner()).take());
}

/// A codec that passes the already-serialized message through untouched.
#[derive(Clone, Copy, Default)]
struct PassThrough;

/// The encoder half of [`PassThrough`].
struct PassThroughEncoder;

/// The decoder half of [`PassThrough`].
struct PassThroughDecoder;

impl Encoder for PassThroughEncoder {
    type Item = Bytes;
    type Error = Status;

    fn encode(&mut self, item: Bytes, buf: &mut EncodeBuf<'_>) -> Result<(), Status> {
        buf.put(item);
        Ok(())
    }
}

impl Decoder for PassThroughDecoder {
    type Item = Bytes;
    type Error = Status;

    fn decode(&mut self, buf: &mut DecodeBuf<'_>) -> Result<Option<Bytes>, Status> {
        Ok(Some(buf.copy_to_bytes(buf.remaining())))
    }
}

impl Codec for PassThrough {
    type Encode = Bytes;
    type Decode = Bytes;
    type Encoder = PassThroughEncoder;
    type Decoder = PassThroughDecoder;

    fn encoder(&mut self) -> PassThroughEncoder {
        PassThroughEncoder
    }

    fn decoder(&mut self) -> PassThroughDecoder {
        PassThroughDecoder
    }
}

/// A connection to one server (two once a stream is opened), with its own
/// runtimes.
///
/// Calls from several Python threads are safe and run concurrently (each
/// blocks its own thread, with the GIL released).
#[pyclass(frozen, module = "uavsim_native")]
struct Channel {
    /// Unary calls: driven by the calling thread (and the keeper when idle).
    unary: Arc<UnaryRuntime>,
    /// Streams: a one-worker runtime and its own connection, made at the
    /// first `stream` call, released by `close`.
    streams: Mutex<Option<StreamsConnection>>,
    /// Where the streams' connection goes.
    endpoint: Endpoint,
    /// `None` once closed.
    channel: Mutex<Option<TonicChannel>>,
    /// `host:port` or the URI as given, for messages.
    #[pyo3(get)]
    address: String,
    /// The process that opened it.
    owner: Owner,
}

/// The streams' runtime and connection.
type StreamsConnection = (Arc<tokio::runtime::Runtime>, TonicChannel);

/// A status as a Python [`RpcFailure`], classified as the Rust client does,
/// except that this call's own deadline expiring is DEADLINE_EXCEEDED (tonic
/// says CANCELLED "Timeout expired"), as grpcio and the gRPC spec have it.
pub(crate) fn failure(status: Status, timeout: Option<f64>) -> PyErr {
    if is_client_timeout(&status) {
        let msg = match timeout {
            Some(t) => format!("Deadline Exceeded: no reply within the call's {t} s deadline"),
            None => "Deadline Exceeded".to_owned(),
        };
        return RpcFailure::new_err((tonic::Code::DeadlineExceeded as i32, msg, None::<String>));
    }
    let err = uavsim_client::Error::from(status);
    RpcFailure::new_err((err.code() as i32, err.message().into_owned(), err.reason()))
}

/// True when tonic failed the call because its deadline passed.
fn is_client_timeout(status: &Status) -> bool {
    let mut cause: Option<&(dyn std::error::Error + 'static)> = std::error::Error::source(status);
    while let Some(e) = cause {
        if e.is::<tonic::TimeoutExpired>() {
            return true;
        }
        cause = e.source();
    }
    false
}

#[pymethods]
impl Channel {
    /// Open a lazily connecting channel to `address` (`host:port` or an
    /// `http://` URI; TLS is not supported here).
    #[new]
    #[pyo3(signature = (address, connect_timeout = 10.0))]
    fn new(address: &str, connect_timeout: f64) -> PyResult<Self> {
        if address.starts_with("https://") {
            return Err(PyValueError::new_err(
                "the native transport has no TLS: use transport='grpcio' for https:// servers",
            ));
        }
        let uri = if address.contains("://") {
            address.to_owned()
        } else {
            format!("http://{address}")
        };
        let endpoint = Endpoint::from_shared(uri)
            .map_err(|e| PyValueError::new_err(format!("bad server address {address:?}: {e}")))?
            .connect_timeout(seconds(connect_timeout, "connect_timeout")?)
            .tcp_nodelay(true);
        let runtime = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .map_err(|e| PyException::new_err(format!("cannot start a tokio runtime: {e}")))?;
        // connect_lazy spawns tonic's buffer worker, so it needs the runtime.
        let channel = {
            let _entered = runtime.enter();
            endpoint.connect_lazy()
        };
        let unary = Arc::new(UnaryRuntime {
            runtime,
            in_flight: AtomicUsize::new(0),
            closed: AtomicBool::new(false),
        });
        let kept = Arc::clone(&unary);
        std::thread::Builder::new()
            .name("uavsim-native-keeper".into())
            .spawn(move || kept.keep())
            .map_err(|e| PyException::new_err(format!("cannot start a thread: {e}")))?;
        Ok(Self {
            unary,
            streams: Mutex::new(None),
            endpoint,
            channel: Mutex::new(Some(channel)),
            address: address.to_owned(),
            owner: Owner::here(),
        })
    }

    /// Call the unary method `path` (`"/uavsim.v1.Simulator/Step"`) with the
    /// serialized `request`; returns the serialized reply.
    ///
    /// `timeout` is the deadline in seconds (sent as `grpc-timeout`),
    /// `metadata` a list of `(key, value)` ASCII pairs. The GIL is released
    /// while the call is in flight; Ctrl-C (KeyboardInterrupt, or whatever a
    /// signal handler raises) cancels the call within 0.1 s and propagates.
    ///
    /// Raises:
    ///     RpcFailure: ``(code, message, reason)`` when the call fails.
    ///     ValueError: a bad path, timeout or metadata entry, or a closed channel.
    ///     RuntimeError: this process is a fork of the one that opened it.
    #[pyo3(signature = (path, request, timeout = None, metadata = None))]
    fn unary<'py>(
        &self,
        py: Python<'py>,
        path: &str,
        request: &[u8],
        timeout: Option<f64>,
        metadata: Option<Vec<(String, String)>>,
    ) -> PyResult<Bound<'py, PyBytes>> {
        self.owner.check("channel")?;
        let path = method_path(path)?;
        let mut req = tonic::Request::new(Bytes::copy_from_slice(request));
        if let Some(t) = timeout {
            req.set_timeout(seconds(t, "timeout")?);
        }
        add_metadata(&mut req, metadata)?;
        let channel = self.live_channel()?;
        let unary = &self.unary;
        let reply = py.detach(move || {
            let _busy = unary.busy();
            block_interruptibly(&unary.runtime, async move {
                let mut grpc = ready(channel).await?;
                grpc.unary(req, path, PassThrough)
                    .await
                    .map(tonic::Response::into_inner)
            })
        })?;
        match reply {
            Ok(bytes) => Ok(PyBytes::new(py, &bytes)),
            Err(status) => Err(failure(status, timeout)),
        }
    }

    /// Open the bidirectional streaming method `path`
    /// (`"/uavsim.v1.Simulator/StepStream"`); returns a [`Stream`] once the
    /// server has answered with its headers (within `timeout` seconds).
    ///
    /// Raises:
    ///     RpcFailure: the server refused the stream or cannot be reached.
    ///     RuntimeError: this process is a fork of the one that opened it.
    #[pyo3(signature = (path, metadata = None, timeout = None))]
    fn stream(
        &self,
        py: Python<'_>,
        path: &str,
        metadata: Option<Vec<(String, String)>>,
        timeout: Option<f64>,
    ) -> PyResult<Stream> {
        self.owner.check("channel")?;
        let path = method_path(path)?;
        let wait = timeout.map(|t| seconds(t, "timeout")).transpose()?;
        let (sender, receiver) = mpsc::unbounded_channel::<Bytes>();
        let mut req = tonic::Request::new(UnboundedReceiverStream::new(receiver));
        add_metadata(&mut req, metadata)?;
        let (runtime, channel) = self.stream_runtime()?;
        let runtime = &runtime;
        let opened = py.detach(move || {
            block_interruptibly(runtime, async move {
                let mut grpc = ready(channel).await?;
                let open = grpc.streaming(req, path, PassThrough);
                let opened = match wait {
                    Some(d) => tokio::time::timeout(d, open).await.map_err(|_| {
                        Status::deadline_exceeded(format!(
                            "the server did not open the stream within {} s",
                            d.as_secs_f64()
                        ))
                    })?,
                    None => open.await,
                };
                opened.map(tonic::Response::into_inner)
            })
        })?;
        match opened {
            Ok(responses) => Ok(Stream {
                runtime: Arc::clone(runtime),
                sender: Mutex::new(Some(sender)),
                responses: Mutex::new(Some(responses)),
                owner: self.owner,
            }),
            Err(status) => Err(failure(status, None)),
        }
    }

    /// Drop this channel's connections (idempotent): calls after it raise
    /// ValueError. Calls and streams already open keep their connection
    /// until they end. In a forked child it only forgets the parent's.
    fn close(&self, py: Python<'_>) {
        if !self.owner.is_here() {
            // A parent's thread may have held a lock at the fork: no waiting.
            if let Ok(mut channel) = self.channel.try_lock() {
                std::mem::forget(channel.take());
            }
            if let Ok(mut streams) = self.streams.try_lock() {
                std::mem::forget(streams.take());
            }
            return;
        }
        let channel = self
            .channel
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .take();
        let streams = self
            .streams
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .take();
        self.unary.closed.store(true, Ordering::Relaxed);
        drop(channel);
        // The last handle on the streams' runtime shuts its worker down:
        // with the GIL released, as that thread may be waiting for it.
        py.detach(move || drop(streams));
    }

    fn __repr__(&self) -> String {
        format!("uavsim_native.Channel({:?})", self.address)
    }
}

impl Drop for Channel {
    fn drop(&mut self) {
        if !self.owner.is_here() {
            // A forked child: the keeper and the streams' worker are the
            // parent's threads, absent here, and dropping a runtime or a
            // connection would wait for or wake them. Leaked instead.
            std::mem::forget(Arc::clone(&self.unary));
            leak(&mut self.streams);
            leak(&mut self.channel);
            return;
        }
        self.unary.closed.store(true, Ordering::Relaxed);
    }
}

impl Channel {
    /// The streams' runtime and connection, made at the first call;
    /// ValueError once the channel is closed.
    fn stream_runtime(&self) -> PyResult<StreamsConnection> {
        let mut streams = self.streams.lock().unwrap_or_else(|e| e.into_inner());
        // Checked under the streams' lock: `close` clears the channel first.
        self.live_channel()?;
        if let Some((rt, ch)) = streams.as_ref() {
            return Ok((Arc::clone(rt), ch.clone()));
        }
        // One worker keeps this connection served between calls: requests
        // queued by `send` are written while Python computes.
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(1)
            .thread_name("uavsim-native")
            .enable_all()
            .build()
            .map_err(|e| PyException::new_err(format!("cannot start a tokio runtime: {e}")))?;
        let channel = {
            let _entered = runtime.enter();
            self.endpoint.connect_lazy()
        };
        let runtime = Arc::new(runtime);
        *streams = Some((Arc::clone(&runtime), channel.clone()));
        Ok((runtime, channel))
    }

    /// A handle on the open channel, or ValueError once closed. (The lock is
    /// held only to clone, never across a GIL release.)
    fn live_channel(&self) -> PyResult<TonicChannel> {
        self.channel
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone()
            .ok_or_else(|| PyValueError::new_err("this uavsim_native.Channel is closed"))
    }
}

/// The unary calls' current-thread runtime, and what its keeper needs.
struct UnaryRuntime {
    runtime: tokio::runtime::Runtime,
    /// Unary calls now driving the runtime.
    in_flight: AtomicUsize,
    /// Set when the channel is closed or dropped: the keeper stops.
    closed: AtomicBool,
}

/// How often the keeper drives an idle unary runtime, and for how long: well
/// within any keepalive timeout (the server's is 20 s), and too short to
/// delay a call that starts meanwhile by more than a millisecond.
const KEEP_EVERY: Duration = Duration::from_millis(500);
/// See [`KEEP_EVERY`].
const KEEP_FOR: Duration = Duration::from_millis(1);

impl UnaryRuntime {
    /// Counts a call as in flight until the guard drops.
    fn busy(&self) -> Busy<'_> {
        self.in_flight.fetch_add(1, Ordering::AcqRel);
        Busy(&self.in_flight)
    }

    /// The keeper thread's loop: while nobody calls, drive the runtime now
    /// and then so that the connection task answers PINGs and sees GOAWAYs.
    /// Once closed, one more drive lets the connection see that its last
    /// handle is gone and shut down.
    fn keep(self: Arc<Self>) {
        loop {
            std::thread::sleep(KEEP_EVERY);
            let closing = self.closed.load(Ordering::Relaxed);
            if self.in_flight.load(Ordering::Acquire) == 0 {
                // The timer is made inside block_on: it needs the runtime.
                self.runtime
                    .block_on(async { tokio::time::sleep(KEEP_FOR).await });
            }
            if closing {
                return;
            }
        }
    }
}

/// Decrements the in-flight count of a [`UnaryRuntime`] when dropped.
struct Busy<'a>(&'a AtomicUsize);

impl Drop for Busy<'_> {
    fn drop(&mut self) {
        self.0.fetch_sub(1, Ordering::AcqRel);
    }
}

/// How long a blocking wait runs with the GIL released before it looks for
/// a pending signal (Ctrl-C): short enough to feel immediate, long enough
/// that a fast call never sees the check.
pub(crate) const SIGNAL_CHECK: Duration = Duration::from_millis(100);

/// Drive `fut` to completion on `runtime`, with the GIL released, stopping
/// every [`SIGNAL_CHECK`] to run Python's signal handlers. A handler that
/// raises (KeyboardInterrupt) drops the future, which cancels the call, and
/// the exception propagates. Must run inside `py.detach`.
fn block_interruptibly<F: std::future::Future>(
    runtime: &tokio::runtime::Runtime,
    fut: F,
) -> PyResult<F::Output> {
    let mut fut = std::pin::pin!(fut);
    loop {
        // The timer is made inside block_on: it needs the runtime's context.
        let slice = async { tokio::time::timeout(SIGNAL_CHECK, fut.as_mut()).await };
        if let Ok(out) = runtime.block_on(slice) {
            return Ok(out);
        }
        Python::attach(|py| py.check_signals())?;
    }
}

/// `secs` as a Duration, or ValueError for a negative, non-finite or huge
/// value (`Duration::from_secs_f64` would panic on those).
pub(crate) fn seconds(secs: f64, what: &str) -> PyResult<Duration> {
    if !(secs.is_finite() && secs > 0.0) {
        return Err(PyValueError::new_err(format!(
            "{what} must be a positive number of seconds, got {secs}"
        )));
    }
    Duration::try_from_secs_f64(secs)
        .map_err(|e| PyValueError::new_err(format!("{what} of {secs} s: {e}")))
}

/// A gRPC client on `channel` with no message size limit (the server sets
/// the limits), once the channel can take a call.
async fn ready(channel: TonicChannel) -> Result<tonic::client::Grpc<TonicChannel>, Status> {
    let mut grpc = tonic::client::Grpc::new(channel)
        .max_decoding_message_size(usize::MAX)
        .max_encoding_message_size(usize::MAX);
    grpc.ready()
        .await
        .map_err(|e| Status::from_error(Box::new(e)))?;
    Ok(grpc)
}

/// A method path (`/package.Service/Method`).
fn method_path(path: &str) -> PyResult<tonic::codegen::http::uri::PathAndQuery> {
    if !path.starts_with('/') {
        return Err(PyValueError::new_err(format!(
            "bad method path {path:?}: it must look like /package.Service/Method"
        )));
    }
    tonic::codegen::http::uri::PathAndQuery::from_str(path)
        .map_err(|e| PyValueError::new_err(format!("bad method path {path:?}: {e}")))
}

/// Adds `(key, value)` ASCII pairs to a request's metadata.
fn add_metadata<T>(
    req: &mut tonic::Request<T>,
    metadata: Option<Vec<(String, String)>>,
) -> PyResult<()> {
    for (key, value) in metadata.unwrap_or_default() {
        let k = MetadataKey::from_bytes(key.as_bytes())
            .map_err(|e| PyValueError::new_err(format!("bad metadata key {key:?}: {e}")))?;
        let v = AsciiMetadataValue::try_from(value.as_str())
            .map_err(|e| PyValueError::new_err(format!("bad metadata value for {key:?}: {e}")))?;
        req.metadata_mut().append(k, v);
    }
    Ok(())
}

/// The module: [`Channel`], [`Stream`], [`RpcFailure`], and the sim's
/// [`world::Pilot`] and [`world::bezier_curve`].
#[pymodule]
fn uavsim_native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Channel>()?;
    m.add_class::<Stream>()?;
    m.add_class::<world::Pilot>()?;
    m.add_function(wrap_pyfunction!(world::bezier_curve, m)?)?;
    m.add("RpcFailure", m.py().get_type::<RpcFailure>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
