"""The bidirectional ``StepStream`` RPC as a pipe of messages, on grpcio or
on the native transport.

:func:`open_pipe` hides the difference between the two: grpcio wants a
request iterator and gives a response iterator, which a queue and a reader
thread turn into blocking ``send``/``get``; the native stream is read
directly, with no thread. :class:`uavsim.StepStream` builds the protocol
(request ids, decoding) on top.
"""

from __future__ import annotations

import abc
import queue
import threading

import grpc

from .._native import rpc_error
from .._proto.uavsim.v1 import uavsim_pb2 as pb
from ..errors import UavsimError
from .transport import Connection

__all__ = ["END", "GrpcioPipe", "NativePipe", "Pipe", "open_pipe"]

#: What a pipe's ``get`` returns when the server ended the stream normally.
END = None

_NAME = "StepStream"


class Pipe(abc.ABC):
    """One open ``StepStream`` call: send requests, get replies in order.

    :meth:`get` returns a ``StreamResponse``, the :class:`UavsimError` the
    stream ended with, or :data:`END` when the server closed it; it raises
    :class:`TimeoutError` when nothing arrived in time (the stream is fine).
    """

    @abc.abstractmethod
    def send(self, request: pb.StreamRequest) -> None:
        """Send one request (raises :class:`UavsimError` when the stream has ended)."""

    @abc.abstractmethod
    def get(self, timeout: float) -> pb.StreamResponse | UavsimError | None:
        """The next reply, the stream's final error, or :data:`END`."""

    @abc.abstractmethod
    def close(self) -> None:
        """Half-close the stream and release what reads it."""


class GrpcioPipe(Pipe):
    """The grpcio stream: a request queue feeds its iterator, a reader thread drains its replies."""

    def __init__(self, conn: Connection):
        """Start the call and its reader thread."""
        self._conn = conn
        self._closed = False
        self._requests: queue.Queue = queue.Queue()
        self._responses: queue.Queue = queue.Queue()
        self._call = conn._stub.StepStream(self._request_iter(), wait_for_ready=False, metadata=conn._metadata)
        # grpcio's response iterator blocks without a timeout: a thread reads
        # it into a queue, whose get() can time out.
        self._reader = threading.Thread(target=self._read, name="uavsim-stepstream", daemon=True)
        self._reader.start()

    def _request_iter(self):
        while True:
            item = self._requests.get()
            if item is END:
                return
            yield item

    def _read(self):
        try:
            for resp in self._call:
                self._responses.put(resp)
        except grpc.RpcError as err:
            # Cancelling is how close() stops a stuck reader: not an error.
            if err.code() != grpc.StatusCode.CANCELLED or not self._closed:
                self._responses.put(self._conn._convert(err, _NAME))
        self._responses.put(END)

    def send(self, request: pb.StreamRequest) -> None:
        self._requests.put(request)

    def get(self, timeout: float):
        try:
            return self._responses.get(timeout=timeout)
        except queue.Empty:
            raise TimeoutError from None

    def close(self) -> None:
        self._closed = True
        self._requests.put(END)
        self._reader.join(timeout=2.0)
        if self._reader.is_alive():
            self._call.cancel()
            self._reader.join(timeout=2.0)


class NativePipe(Pipe):
    """The ``uavsim_native`` stream, read on the calling thread."""

    def __init__(self, conn: Connection):
        """Open the native stream (the server must answer within ``conn.timeout``)."""
        self._conn = conn
        try:
            self._stream = conn._stub.open_stream(conn._metadata, conn.timeout)
        except grpc.RpcError as err:
            raise conn._convert(err, _NAME) from None
        self._failure = conn._stub.module.RpcFailure

    def send(self, request: pb.StreamRequest) -> None:
        try:
            self._stream.send(request.SerializeToString())
        except self._failure as exc:
            raise self._conn._convert(rpc_error(exc), _NAME) from None

    def get(self, timeout: float):
        try:
            data = self._stream.recv(timeout)
        except self._failure as exc:  # the stream ended with this status
            return self._conn._convert(rpc_error(exc), _NAME)
        # (TimeoutError, our wait running out, passes through.)
        return END if data is None else pb.StreamResponse.FromString(data)

    def close(self) -> None:
        self._stream.close()


def open_pipe(conn: Connection) -> Pipe:
    """Open a ``StepStream`` call on ``conn``'s transport.

    Raises:
        ValueError: the connection is closed.
        UavsimError: the native transport could not open the stream.
    """
    conn._check_open()
    return NativePipe(conn) if conn.transport == "native" else GrpcioPipe(conn)
