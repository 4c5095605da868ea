//! [`Stream`]: one open `StepStream` of serialized messages on the
//! channel's streams connection, served by its one-worker runtime.

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use bytes::Bytes;
use pyo3::exceptions::{PyRuntimeError, PyTimeoutError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyBytes;
use tokio::sync::mpsc;
use tonic::codec::Streaming;
use tonic::Status;

use crate::{failure, leak, seconds, Owner, RpcFailure, SIGNAL_CHECK};

/// Why [`Stream::recv`] returned without a message.
enum RecvStop {
    /// Another thread holds the receiving half.
    Busy,
    /// The stream was closed here.
    Closed,
    /// A signal handler raised (KeyboardInterrupt) during the wait.
    Signal(PyErr),
}

/// One open bidirectional stream of serialized messages.
///
/// `send` queues a message and returns at once (the runtime's worker writes
/// it); `recv` waits for the next message from the server. One thread
/// should receive; sending from another is fine.
#[pyclass(frozen, module = "uavsim_native")]
pub(crate) struct Stream {
    pub(crate) runtime: Arc<tokio::runtime::Runtime>,
    /// `None` once half-closed.
    pub(crate) sender: Mutex<Option<mpsc::UnboundedSender<Bytes>>>,
    /// `None` once closed.
    pub(crate) responses: Mutex<Option<Streaming<Bytes>>>,
    /// The process that opened it (a forked child may not use it).
    pub(crate) owner: Owner,
}

#[pymethods]
impl Stream {
    /// Queue one serialized request.
    ///
    /// Raises:
    ///     ValueError: the stream was closed here.
    ///     RpcFailure: UNAVAILABLE, the stream has already ended.
    ///     RuntimeError: this process is a fork of the one that opened it.
    fn send(&self, request: &[u8]) -> PyResult<()> {
        self.owner.check("stream")?;
        let guard = self.sender.lock().unwrap_or_else(|e| e.into_inner());
        let Some(sender) = guard.as_ref() else {
            return Err(PyValueError::new_err("this stream is closed"));
        };
        sender.send(Bytes::copy_from_slice(request)).map_err(|_| {
            RpcFailure::new_err((
                tonic::Code::Unavailable as i32,
                "the step stream has ended".to_owned(),
                None::<String>,
            ))
        })
    }

    /// The next serialized reply, or `None` when the server ended the
    /// stream. `timeout` (seconds, 0 to poll) bounds the wait; when it
    /// passes, TimeoutError is raised and the stream stays usable. Ctrl-C
    /// interrupts the wait within 0.1 s (the stream stays usable then too).
    ///
    /// Raises:
    ///     RpcFailure: the stream failed, with its status.
    ///     TimeoutError: nothing arrived within `timeout`.
    ///     ValueError: the stream was closed here, or a bad timeout.
    ///     RuntimeError: another thread is receiving on this stream, or this
    ///         process is a fork of the one that opened it.
    #[pyo3(signature = (timeout = None))]
    fn recv<'py>(
        &self,
        py: Python<'py>,
        timeout: Option<f64>,
    ) -> PyResult<Option<Bound<'py, PyBytes>>> {
        self.owner.check("stream")?;
        let wait = match timeout {
            Some(0.0) => Some(Duration::ZERO),
            Some(t) => Some(seconds(t, "timeout")?),
            None => None,
        };
        let runtime = &self.runtime;
        let responses = &self.responses;
        // Everything that waits (the lock included) runs with the GIL
        // released, so a receiver never holds the lock while it waits for
        // the GIL. One receiver at a time: a second one is an error, not a
        // wait, since replies must be read in order by one reader.
        let got = py.detach(
            move || -> Result<Option<Result<Option<Bytes>, Status>>, RecvStop> {
                let deadline = wait.map(|d| Instant::now() + d);
                loop {
                    let slice = deadline.map_or(SIGNAL_CHECK, |end| {
                        end.saturating_duration_since(Instant::now())
                            .min(SIGNAL_CHECK)
                    });
                    {
                        let mut guard = match responses.try_lock() {
                            Ok(g) => g,
                            Err(std::sync::TryLockError::Poisoned(p)) => p.into_inner(),
                            Err(std::sync::TryLockError::WouldBlock) => return Err(RecvStop::Busy),
                        };
                        let Some(stream) = guard.as_mut() else {
                            return Err(RecvStop::Closed);
                        };
                        // Streaming::message is cancel-safe: a wait cut at the
                        // end of a slice loses nothing. (A zero slice still
                        // polls once: timeout polls the message first.)
                        let waited = runtime.block_on(async {
                            tokio::time::timeout(slice, stream.message()).await
                        });
                        if let Ok(message) = waited {
                            return Ok(Some(message));
                        }
                    }
                    // The lock is free while signal handlers run, so a
                    // handler may close this stream without deadlocking.
                    if deadline.is_some_and(|end| Instant::now() >= end) {
                        return Ok(None);
                    }
                    Python::attach(|py| py.check_signals()).map_err(RecvStop::Signal)?;
                }
            },
        );
        match got {
            Err(RecvStop::Busy) => Err(PyRuntimeError::new_err(
                "another thread is receiving on this stream",
            )),
            Err(RecvStop::Closed) => Err(PyValueError::new_err("this stream is closed")),
            Err(RecvStop::Signal(err)) => Err(err),
            Ok(None) => Err(PyTimeoutError::new_err(format!(
                "no stream response within {} s",
                timeout.unwrap_or_default()
            ))),
            Ok(Some(Ok(Some(bytes)))) => Ok(Some(PyBytes::new(py, &bytes))),
            Ok(Some(Ok(None))) => Ok(None),
            Ok(Some(Err(status))) => Err(failure(status, None)),
        }
    }

    /// Half-close (no more requests), read what the server still sends for
    /// up to `drain` seconds, then drop the stream (idempotent).
    #[pyo3(signature = (drain = 2.0))]
    fn close(&self, py: Python<'_>, drain: f64) {
        if !self.owner.is_here() {
            // A forked child: the parent's stream is left to the parent.
            return;
        }
        drop(self.sender.lock().unwrap_or_else(|e| e.into_inner()).take());
        let limit = seconds(drain, "drain").unwrap_or(Duration::ZERO);
        let runtime = &self.runtime;
        let responses = &self.responses;
        // As in recv: the lock is taken with the GIL released (a receiver in
        // another thread finishes first).
        py.detach(move || {
            let taken = responses.lock().unwrap_or_else(|e| e.into_inner()).take();
            if let Some(mut stream) = taken {
                runtime.block_on(async move {
                    let drained = async { while let Ok(Some(_)) = stream.message().await {} };
                    let _ = tokio::time::timeout(limit, drained).await;
                })
            }
        });
    }
}

impl Drop for Stream {
    fn drop(&mut self) {
        if !self.owner.is_here() {
            // In a forked child the runtime's worker does not exist and the
            // socket is the parent's: dropping the halves would wake that
            // absent worker, so they are leaked instead.
            std::mem::forget(Arc::clone(&self.runtime));
            leak(&mut self.sender);
            leak(&mut self.responses);
        }
    }
}
