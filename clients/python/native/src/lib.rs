//! `uavsim_native`: the uavsim Python client's native unary transport.
//!
//! grpcio's synchronous stack spends about half a millisecond of CPU per call
//! on the 2-core machines this project is measured on (its Python layer, its
//! C core and their thread hand-offs), which bounds a one-world Python step
//! far above what the server needs. This module makes the same unary calls
//! with tonic on a current-thread tokio runtime that runs on the calling
//! Python thread (with the GIL released): the request future, tonic's buffer
//! worker and the HTTP/2 connection are all polled by that one thread, so a
//! call costs no thread hand-off on the client side.
//!
//! It moves bytes only: Python serializes the request with the generated
//! protobuf classes and parses the reply the same way, so both transports
//! share every message definition and all decoding. Streams stay on grpcio.
//!
//! Failures raise [`RpcFailure`] with the gRPC status code and message; a
//! call cut off by a broken connection is UNAVAILABLE, as the Rust client
//! reports it.

use std::str::FromStr;
use std::time::Duration;

use bytes::{Buf, BufMut, Bytes};
use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyBytes;
use tonic::codec::{Codec, DecodeBuf, Decoder, EncodeBuf, Encoder};
use tonic::metadata::{AsciiMetadataValue, MetadataKey};
use tonic::transport::{Channel as TonicChannel, Endpoint};
use tonic::Status;

create_exception!(
    uavsim_native,
    RpcFailure,
    PyException,
    "A failed call: args are (code, message), code a gRPC status code number."
);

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

/// A connection to one server, with its own current-thread runtime.
///
/// Calls from several Python threads are safe: tokio lets one thread at a
/// time drive the runtime and the others' calls wait their turn.
#[pyclass(frozen, module = "uavsim_native")]
struct Channel {
    runtime: tokio::runtime::Runtime,
    channel: TonicChannel,
    /// `host:port` or the URI as given, for messages.
    #[pyo3(get)]
    address: String,
}

/// A status as a Python [`RpcFailure`], classified as the Rust client does,
/// except that this call's own deadline expiring is DEADLINE_EXCEEDED (tonic
/// says CANCELLED "Timeout expired"), as grpcio and the gRPC spec have it.
fn failure(status: Status, timeout: Option<f64>) -> PyErr {
    if is_client_timeout(&status) {
        let msg = match timeout {
            Some(t) => format!("Deadline Exceeded: no reply within the call's {t} s deadline"),
            None => "Deadline Exceeded".to_owned(),
        };
        return RpcFailure::new_err((tonic::Code::DeadlineExceeded as i32, msg));
    }
    let err = uavsim_client::Error::from(status);
    RpcFailure::new_err((err.code() as i32, err.message().into_owned()))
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
        if !(connect_timeout.is_finite() && connect_timeout > 0.0) {
            return Err(PyValueError::new_err(format!(
                "connect_timeout must be a positive number of seconds, got {connect_timeout}"
            )));
        }
        let uri = if address.contains("://") {
            address.to_owned()
        } else {
            format!("http://{address}")
        };
        let endpoint = Endpoint::from_shared(uri)
            .map_err(|e| PyValueError::new_err(format!("bad server address {address:?}: {e}")))?
            .connect_timeout(Duration::from_secs_f64(connect_timeout))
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
        Ok(Self {
            runtime,
            channel,
            address: address.to_owned(),
        })
    }

    /// Call the unary method `path` (`"/uavsim.v1.Simulator/Step"`) with the
    /// serialized `request`; returns the serialized reply.
    ///
    /// `timeout` is the deadline in seconds (sent as `grpc-timeout`),
    /// `metadata` a list of `(key, value)` ASCII pairs. The GIL is released
    /// while the call is in flight.
    ///
    /// Raises:
    ///     RpcFailure: ``(code, message)`` when the call fails.
    ///     ValueError: a bad path, timeout or metadata entry.
    #[pyo3(signature = (path, request, timeout = None, metadata = None))]
    fn unary<'py>(
        &self,
        py: Python<'py>,
        path: &str,
        request: &[u8],
        timeout: Option<f64>,
        metadata: Option<Vec<(String, String)>>,
    ) -> PyResult<Bound<'py, PyBytes>> {
        let path = tonic::codegen::http::uri::PathAndQuery::from_str(path)
            .map_err(|e| PyValueError::new_err(format!("bad method path {path:?}: {e}")))?;
        let mut req = tonic::Request::new(Bytes::copy_from_slice(request));
        if let Some(t) = timeout {
            if !(t.is_finite() && t > 0.0) {
                return Err(PyValueError::new_err(format!(
                    "timeout must be a positive number of seconds, got {t}"
                )));
            }
            req.set_timeout(Duration::from_secs_f64(t));
        }
        for (key, value) in metadata.unwrap_or_default() {
            let k = MetadataKey::from_bytes(key.as_bytes())
                .map_err(|e| PyValueError::new_err(format!("bad metadata key {key:?}: {e}")))?;
            let v = AsciiMetadataValue::try_from(value.as_str()).map_err(|e| {
                PyValueError::new_err(format!("bad metadata value for {key:?}: {e}"))
            })?;
            req.metadata_mut().append(k, v);
        }
        let channel = self.channel.clone();
        let runtime = &self.runtime;
        let reply = py.detach(move || {
            runtime.block_on(async move {
                let mut grpc = tonic::client::Grpc::new(channel)
                    .max_decoding_message_size(usize::MAX)
                    .max_encoding_message_size(usize::MAX);
                grpc.ready()
                    .await
                    .map_err(|e| Status::from_error(Box::new(e)))?;
                grpc.unary(req, path, PassThrough)
                    .await
                    .map(tonic::Response::into_inner)
            })
        });
        match reply {
            Ok(bytes) => Ok(PyBytes::new(py, &bytes)),
            Err(status) => Err(failure(status, timeout)),
        }
    }

    fn __repr__(&self) -> String {
        format!("uavsim_native.Channel({:?})", self.address)
    }
}

/// The module: [`Channel`] and [`RpcFailure`].
#[pymodule]
fn uavsim_native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Channel>()?;
    m.add("RpcFailure", m.py().get_type::<RpcFailure>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
