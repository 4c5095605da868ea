"""Start and stop a uavsim server binary, for tests and notebooks.

The binary is found, in order, from the ``binary`` argument, the
``UAVSIM_SERVER_BIN`` environment variable, ``<repo>/target/release/uavsim-server``
and ``<repo>/target/debug/uavsim-server`` (the newer of the two when both
exist; ``<repo>`` is found by walking up from the working directory and from
this file), and finally ``uavsim-server`` on ``PATH``.

Usage::

    from uavsim.testing import running_server

    with running_server() as server:
        client = uavsim.Client(server.address)

In pytest, ``from uavsim.testing import uavsim_server`` in a ``conftest.py``
provides the session-scoped fixture ``uavsim_server`` (a running
:class:`ServerProcess`).

The server is started with ``--listen HOST:PORT``. By default (``port=0``) the
server binds an ephemeral port itself and the bound address is parsed from
the ``uavsim-server listening on <addr>`` line it prints at start-up (no race
for the port); ``port=None`` picks a free port first instead. Either way the
server counts as up once it answers ``GetServerInfo``.
"""

from __future__ import annotations

import collections
import contextlib
import os
import re
import shutil
import socket
import subprocess
import threading
import time
from collections.abc import Iterator, Sequence
from pathlib import Path

__all__ = [
    "ServerProcess",
    "find_server_binary",
    "find_repo_root",
    "free_port",
    "running_server",
    "uavsim_server",
    "ServerNotFound",
    "HOVER",
    "SPIN",
]

#: Actions close to hover thrust at sea level (a1 = a2 = 0.5837 hovers): episodes go on.
HOVER = (0.59, 0.59)
#: Actions that spin the UAV up (a2 > a1): |omega| passes the 20 rad/s limit
#: after about 1.2 s (24 steps), ending the episode (EVADER_SPIN).
SPIN = (0.0, 1.0)

_ANSI = re.compile(r"\x1b\[[0-9;]*[A-Za-z]")
_LISTENING = re.compile(r"listening on\s+(\S+:\d+)")
_ADDR = re.compile(r"((?:\d{1,3}\.){3}\d{1,3}|\[[0-9A-Fa-f:]+\]|localhost):(\d{1,5})\b")


class ServerNotFound(FileNotFoundError):
    """No uavsim-server binary could be found (the message lists where it looked)."""


def find_repo_root(start: Path | None = None) -> Path | None:
    """The uavsim repository root above ``start`` (default: cwd, then this file), or ``None``.

    A directory counts as the root when it holds ``proto/uavsim/v1/uavsim.proto``.
    """
    starts = [Path(start)] if start is not None else [Path.cwd(), Path(__file__).resolve().parent]
    for s in starts:
        for d in [s, *s.parents]:
            if (d / "proto" / "uavsim" / "v1" / "uavsim.proto").is_file():
                return d
    return None


def find_server_binary(binary: os.PathLike | None = None) -> Path:
    """Locate the ``uavsim-server`` binary (see the module docstring for the order).

    Raises:
        ServerNotFound: nothing found; the message lists the places searched.
    """
    looked: list[str] = []
    if binary is not None:
        p = Path(binary)
        if p.is_file():
            return p
        raise ServerNotFound(f"uavsim-server binary {p} does not exist")
    env = os.environ.get("UAVSIM_SERVER_BIN")
    if env:
        p = Path(env)
        if p.is_file():
            return p
        raise ServerNotFound(f"UAVSIM_SERVER_BIN={env} does not exist")
    looked.append("$UAVSIM_SERVER_BIN (unset)")
    root = find_repo_root()
    if root is not None:
        cands = [root / "target" / "release" / "uavsim-server", root / "target" / "debug" / "uavsim-server"]
        looked.extend(str(c) for c in cands)
        found = [c for c in cands if c.is_file()]
        if found:
            return max(found, key=lambda c: c.stat().st_mtime)
    else:
        looked.append("<repo>/target/{release,debug}/uavsim-server (no repository found above the cwd)")
    which = shutil.which("uavsim-server")
    if which:
        return Path(which)
    looked.append("uavsim-server on PATH")
    raise ServerNotFound(
        "no uavsim-server binary found; build it with `cargo build -p uavsim-server` "
        "or set UAVSIM_SERVER_BIN. Looked in: " + "; ".join(looked)
    )


def free_port(host: str = "127.0.0.1") -> int:
    """A TCP port that is free on ``host`` right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return s.getsockname()[1]


class ServerProcess:
    """A uavsim server child process.

    Args:
        binary: path of the server binary (default: :func:`find_server_binary`).
        host: interface to listen on.
        port: ``0`` (default) lets the server bind one and parses the bound
            address from its start-up line; ``None`` picks a free port first;
            any other value is used as is.
        args: extra command-line arguments for the server.
        env: extra environment variables for the server.
        startup_timeout: seconds to wait for the server to answer.
        token: require this bearer token on every RPC (the server's
            ``--token``, passed through ``UAVSIM_TOKEN`` so that it stays out
            of the process list); the start-up probe sends it. Clients must
            pass ``token=`` (or set ``UAVSIM_TOKEN``) too.

    Attributes:
        address: ``"host:port"`` once started.
        token: the required token, or ``None``.
        process: the :class:`subprocess.Popen`.
    """

    def __init__(
        self,
        binary: os.PathLike | None = None,
        *,
        host: str = "127.0.0.1",
        port: int | None = 0,
        args: Sequence[str] = (),
        env: dict | None = None,
        startup_timeout: float = 60.0,
        token: str | None = None,
    ):
        """Configure (does not start; call :meth:`start` or use ``with``)."""
        self.token = token
        self.binary = Path(binary) if binary is not None else None
        self.host = host
        self.port = port
        self.args = list(args)
        self.env = dict(env or {})
        self.startup_timeout = float(startup_timeout)
        self.address: str | None = None
        self.process: subprocess.Popen | None = None
        self._lines: collections.deque[str] = collections.deque(maxlen=2000)
        self._bound: str | None = None
        self._bound_event = threading.Event()
        self._reader: threading.Thread | None = None

    # -- output ------------------------------------------------------------

    def _read(self, stream) -> None:
        for raw in iter(stream.readline, ""):
            line = _ANSI.sub("", raw.rstrip("\n"))
            self._lines.append(line)
            if self._bound is None:
                lm = _LISTENING.search(line)
                for m in _ADDR.finditer(lm.group(1) if lm else (line if "listen" in line.lower() else "")):
                    if int(m.group(2)) != 0:
                        host = m.group(1)
                        if host in ("0.0.0.0", "[::]"):
                            host = "127.0.0.1"
                        self._bound = f"{host}:{m.group(2)}"
                        self._bound_event.set()
                        break
        stream.close()

    def output(self) -> str:
        """The server's captured stdout and stderr (the last 2,000 lines)."""
        return "\n".join(self._lines)

    # -- lifetime ------------------------------------------------------------

    def start(self) -> ServerProcess:
        """Start the server and wait until it answers ``GetServerInfo``.

        Raises:
            ServerNotFound: no binary.
            RuntimeError: the server exited or did not answer in time (the
                message carries the end of its output).
        """
        from .client import Client
        from .errors import UavsimError

        binary = self.binary or find_server_binary()
        self.binary = binary
        port = free_port(self.host) if self.port is None else int(self.port)
        listen = f"{self.host}:{port}"
        env = {**os.environ, **self.env}
        if self.token is not None:
            env["UAVSIM_TOKEN"] = self.token
        else:
            # A token in this process's environment is for its clients, not a server requirement.
            env.pop("UAVSIM_TOKEN", None)
        env.setdefault("NO_COLOR", "1")
        env.setdefault("RUST_LOG_STYLE", "never")
        self.process = subprocess.Popen(
            [str(binary), "--listen", listen, *self.args],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            text=True,
            bufsize=1,
            env=env,
        )
        self._reader = threading.Thread(target=self._read, args=(self.process.stdout,), daemon=True)
        self._reader.start()
        deadline = time.monotonic() + self.startup_timeout
        address = listen if port != 0 else None
        last_err: BaseException | None = None
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                self._reader.join(timeout=1.0)
                raise RuntimeError(
                    f"uavsim-server ({binary}) exited with code {self.process.returncode} during start-up:\n"
                    + self.output()[-4000:]
                )
            if address is None:
                if self._bound_event.wait(timeout=0.1):
                    address = self._bound
                continue
            try:
                with Client(address, connect_timeout=1.0, timeout=2.0, token=self.token or "") as c:
                    c.server_info()
                self.address = address
                return self
            except UavsimError as exc:
                last_err = exc
                time.sleep(0.05)
        self.stop()
        raise RuntimeError(
            f"uavsim-server ({binary}) did not answer at {address or '<no address logged>'} "
            f"within {self.startup_timeout} s (last error: {last_err}):\n" + self.output()[-4000:]
        )

    def stop(self, timeout: float = 10.0) -> int | None:
        """Stop the server (SIGTERM, then SIGKILL after ``timeout``); returns its exit code."""
        p = self.process
        if p is None:
            return None
        if p.poll() is None:
            p.terminate()
            try:
                p.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout=timeout)
        if self._reader is not None:
            self._reader.join(timeout=2.0)
        return p.returncode

    @property
    def running(self) -> bool:
        """True while the child process is alive."""
        return self.process is not None and self.process.poll() is None

    def __enter__(self) -> ServerProcess:
        """Start the server."""
        return self.start()

    def __exit__(self, *exc) -> None:
        """Stop the server."""
        self.stop()

    def __repr__(self) -> str:
        """Binary and address."""
        return f"ServerProcess({str(self.binary)!r}, address={self.address!r})"


@contextlib.contextmanager
def running_server(binary: os.PathLike | None = None, **kwargs) -> Iterator[ServerProcess]:
    """Context manager: start a :class:`ServerProcess`, yield it, stop it."""
    server = ServerProcess(binary, **kwargs)
    server.start()
    try:
        yield server
    finally:
        server.stop()


try:  # the pytest fixture, only when pytest is installed
    import pytest as _pytest
except ImportError:  # pragma: no cover
    _pytest = None

if _pytest is not None:

    @_pytest.fixture(scope="session")
    def uavsim_server() -> Iterator[ServerProcess]:
        """Session-scoped pytest fixture: a running uavsim server (a :class:`ServerProcess`).

        Fails the dependent tests with a clear message when no binary is found.
        """
        try:
            binary = find_server_binary()
        except ServerNotFound as exc:
            _pytest.fail(str(exc), pytrace=False)
        with running_server(binary) as server:
            yield server

else:  # pragma: no cover
    uavsim_server = None
