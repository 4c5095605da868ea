"""The native unary transport (``Client(transport="native")``) gives the same
episodes and the same errors as grpcio, against the real server."""

import re
import time

import grpc
import numpy as np
import pytest

# make venv installs the extension: a missing one fails here, it is not skipped.
import uavsim_native  # noqa: E402

import uavsim
from uavsim._proto.uavsim.v1 import uavsim_pb2 as pb
from uavsim.client.stream import NativePipe
from uavsim.testing import HOVER, SPIN, ServerProcess, free_port, running_server

TRANSPORTS = ("grpcio", "native")


def _episode(address, transport, scenario, autoreset, steps=300, n=4):
    """Every array of `steps` steps of random actions, as one dict of lists."""
    rng = np.random.default_rng(7)
    out = {}
    with uavsim.Client(address, transport=transport) as c:
        assert c.transport == transport
        with c.create_session(scenario, num_worlds=n, seed=11, autoreset=autoreset) as s:
            agent = s.join("evader")
            obs, dt = agent.reset()
            out["reset"] = [obs, dt]
            for _ in range(steps):
                act = rng.uniform(0.3, 0.8, size=(n, 2))
                act[-1] = SPIN  # the last world spins out every ~24 steps: episode ends and resets
                r = agent.step(act)
                for name in (
                    "observations",
                    "rewards",
                    "terminated",
                    "truncated",
                    "dt_min",
                    "outcome",
                    "reset",
                    "episode_steps",
                    "final_observations",
                    "final_dt_min",
                ):
                    out.setdefault(name, []).append(getattr(r, name))
                out.setdefault("tick", []).append(r.tick)
    return out


@pytest.mark.parametrize("scenario,autoreset", [("fly_to_point", "next_step"), ("evade", "same_step")])
def test_identical_episodes(address, scenario, autoreset):
    a = _episode(address, "grpcio", scenario, autoreset)
    b = _episode(address, "native", scenario, autoreset)
    assert a.keys() == b.keys()
    for name in a:
        for x, y in zip(a[name], b[name]):
            if x is None or y is None:
                assert x is None and y is None, name
            else:
                np.testing.assert_array_equal(x, y, err_msg=name)
    # The run did go through episode ends and resets, not just mid-flight steps.
    assert sum(int(t.sum()) for t in a["terminated"]) >= 5
    assert sum(int(r.sum()) for r in a["reset"][2:]) >= 5


def _error_of(address, transport, action):
    with uavsim.Client(address, transport=transport) as c:
        try:
            action(c)
        except uavsim.UavsimError as exc:
            return type(exc), exc.code, exc.details
    raise AssertionError(f"{transport}: no error")


def _step_out_of_range(c):
    with c.create_session("fly_to_point", num_worlds=2, seed=1) as s:
        a = s.join("evader")
        a.reset()
        a.step(np.array([[0.5, 0.5], [1.5, 0.5]]), validate=False)  # the server must reject it


def _step_not_finite(c):
    with c.create_session("fly_to_point", num_worlds=1, seed=1) as s:
        a = s.join("evader")
        a.reset()
        a.step(np.array([[np.nan, 0.5]]), validate=False)


def _wrong_length(c):
    with c.create_session("fly_to_point", num_worlds=3, seed=1) as s:
        a = s.join("evader")
        a.reset()
        a.step(np.full((2, 2), 0.5), validate=False)


def _unknown_session(c):
    c.get_session("no-such-session")


def _role_taken(c):
    with c.create_session("fly_to_point", num_worlds=1, seed=1) as s:
        s.join("evader")
        s.join("evader")


@pytest.mark.parametrize(
    "action,cls,code",
    [
        (_step_out_of_range, uavsim.InvalidArgument, grpc.StatusCode.INVALID_ARGUMENT),
        (_step_not_finite, uavsim.InvalidArgument, grpc.StatusCode.INVALID_ARGUMENT),
        (_wrong_length, uavsim.InvalidArgument, grpc.StatusCode.INVALID_ARGUMENT),
        (_unknown_session, uavsim.NotFound, grpc.StatusCode.NOT_FOUND),
        (_role_taken, uavsim.AlreadyExists, grpc.StatusCode.ALREADY_EXISTS),
    ],
)
def test_same_errors_as_grpcio(address, action, cls, code):
    got = {t: _error_of(address, t, action) for t in TRANSPORTS}
    for t, (exc_cls, exc_code, details) in got.items():
        assert exc_cls is cls and exc_code is code, (t, got)
        assert details, t
    # The server's message, word for word (session ids differ between runs).
    same = [re.sub(r"s\d+-[0-9a-f]+", "<session>", got[t][2]) for t in TRANSPORTS]
    assert same[0] == same[1], got


def test_bad_input_loses_nothing(address):
    """A rejected step leaves the episode where it was: the next good step
    gives what it would have given without the bad one."""
    results = {}
    for t in TRANSPORTS:
        with uavsim.Client(address, transport=t) as c, c.create_session("fly_to_point", num_worlds=2, seed=3) as s:
            a = s.join("evader")
            a.reset()
            a.step(np.full((2, 2), 0.6))
            with pytest.raises(uavsim.InvalidArgument):
                a.step(np.array([[np.inf, 0.5], [0.5, 0.5]]), validate=False)
            results[t] = a.step(np.full((2, 2), 0.6))
    np.testing.assert_array_equal(results["grpcio"].observations, results["native"].observations)
    # reset, good step, rejected step, good step: three ticks, two steps taken.
    for r in results.values():
        assert r.tick == 3
        np.testing.assert_array_equal(r.episode_steps, [2, 2])


def test_dead_server_is_unavailable_at_once():
    port = free_port()
    for t in TRANSPORTS:
        t0 = time.monotonic()
        with pytest.raises(uavsim.Unavailable) as e:
            uavsim.Client(f"127.0.0.1:{port}", transport=t, connect_timeout=5)
        assert time.monotonic() - t0 < 4, t
        assert f"127.0.0.1:{port}" in str(e.value), t


def test_client_deadline_is_deadline_exceeded(address):
    """The call's own deadline passing (the partner never comes, the server's
    barrier deadline is longer) is DEADLINE_EXCEEDED on both transports."""
    for t in TRANSPORTS:
        with uavsim.Client(address, transport=t) as c, c.create_session("intercept", num_worlds=1, seed=1) as s:
            ev = s.join("evader")
            t0 = time.monotonic()
            with pytest.raises(uavsim.DeadlineExceeded) as e:
                ev.reset(timeout=2.0)
            assert 1.5 < time.monotonic() - t0 < 8, t
            assert not e.value.barrier, t  # our deadline, not the server's barrier


def test_deadline_kind_comes_from_the_reason(address):
    """DEADLINE_EXCEEDED is the barrier only when the server says so with
    reason BARRIER_TIMEOUT; the call's own deadline (reason CALL_DEADLINE,
    or none when the client's timer fired) is not retried, on both
    transports. Nothing is inferred from timing or message text."""
    from uavsim._native import NativeRpcError

    class Answering:
        """A stub whose Reset fails with the given status at once."""

        def __init__(self, stub, code, details, reason):
            self.stub, self.code, self.details, self.reason = stub, code, details, reason

        def __getattr__(self, name):
            if name != "Reset":
                return getattr(self.stub, name)

            def fail(*args, **kwargs):
                raise NativeRpcError(self.code, self.details, self.reason)

            return fail

    dl = grpc.StatusCode.DEADLINE_EXCEEDED
    for t in TRANSPORTS:
        with uavsim.Client(address, transport=t) as c, c.create_session("fly_to_point", num_worlds=1, seed=1) as s:
            ev = s.join("evader")
            real = c._stub
            for reason, barrier in [("CALL_DEADLINE", False), (None, False), ("BARRIER_TIMEOUT", True)]:
                c._stub = Answering(real, dl, "Timeout expired", reason)
                with pytest.raises(uavsim.DeadlineExceeded) as e:
                    c._call(
                        "Reset",
                        pb.ResetRequest(session_id=s.session_id, agent_id=ev.agent_id),
                        timeout=2.0,
                    )
                assert e.value.reason == reason and e.value.barrier is barrier, (t, reason)
            c._stub = real
            ev.reset()  # (nothing was lost: the session still answers)


def test_server_stopping_mid_session_is_unavailable(uavsim_server):
    with running_server(uavsim_server.binary) as srv:
        c = uavsim.Client(srv.address, transport="native")
        s = c.create_session("fly_to_point", num_worlds=1, seed=1)
        a = s.join("evader")
        a.reset()
        a.step(np.array([HOVER]))
        srv.stop()
        with pytest.raises(uavsim.Unavailable):
            a.step(np.array([HOVER]))
        with pytest.raises(uavsim.Unavailable):
            a.stream()
        c.close()


def test_token(uavsim_server):
    with ServerProcess(uavsim_server.binary, token="s3cret-native") as srv:
        with uavsim.Client(srv.address, transport="native", token="s3cret-native") as c:
            assert c.server_info().protocol_version == "uavsim.v1"
        codes = {}
        for t in TRANSPORTS:
            with pytest.raises(uavsim.UavsimError) as e:
                uavsim.Client(srv.address, transport=t, token="wrong")
            codes[t] = e.value.code
        assert codes["native"] == codes["grpcio"] == grpc.StatusCode.UNAUTHENTICATED


def test_stream_and_futures_on_the_native_client(address):
    """Unary steps (native), a future (grpcio) and a stream (native) advance
    one session in turn."""
    with uavsim.Client(address, transport="native") as c, c.create_session("fly_to_point", num_worlds=2, seed=5) as s:
        a = s.join("evader")
        a.reset()
        r1 = a.step(np.full((2, 2), 0.6))
        r2 = a.step_async(np.full((2, 2), 0.6)).result(timeout=10)
        with a.stream() as st:
            assert isinstance(st._pipe, NativePipe)
            r3 = st.step(np.full((2, 2), 0.6))
        r4 = a.step(np.full((2, 2), 0.6))
        assert (r1.tick, r2.tick, r3.tick, r4.tick) == (2, 3, 4, 5)


def test_stream_recv_timeout_keeps_the_stream(address):
    """A recv that times out (the partner has not come) raises
    DeadlineExceeded, and the reply still arrives on a later recv."""
    with uavsim.Client(address, transport="native") as c, c.create_session("intercept", num_worlds=1, seed=2) as s:
        ev, ic = s.join("evader"), s.join("interceptor")
        with ev.stream() as st:
            st.send_reset(seed=3)
            with pytest.raises(uavsim.DeadlineExceeded):
                st.recv(timeout=0.3)
            ic.reset(seed=3)  # completes the tick
            obs, dt = st.recv(timeout=10)
            assert obs.shape == (1, 13)


def test_stream_on_a_closed_session_reports_it(address):
    with uavsim.Client(address, transport="native") as c:
        s = c.create_session("fly_to_point", num_worlds=1, seed=2)
        a = s.join("evader")
        with a.stream() as st:
            st.reset()
            s.close()
            with pytest.raises(uavsim.UavsimError) as e:
                st.step(np.array([HOVER]))
            assert e.value.code in (
                grpc.StatusCode.NOT_FOUND,
                grpc.StatusCode.ABORTED,
                grpc.StatusCode.FAILED_PRECONDITION,
            ), e.value


def test_closing_the_client_releases_its_roles(address):
    """Client.close() drops the native connection, so the server lets the
    role go as it does for a closed grpcio channel."""
    with uavsim.Client(address) as owner, owner.create_session("fly_to_point", num_worlds=1, seed=6) as s:
        c = uavsim.Client(address, transport="native")
        c.join(s.join_ticket, "evader").reset()
        c.close()
        deadline = time.monotonic() + 5
        while True:
            try:
                agent = owner.join(s.session_id, "evader")
                break
            except uavsim.AlreadyExists:
                assert time.monotonic() < deadline, "the closed client still holds the role"
                time.sleep(0.05)
        assert agent.step(np.array([HOVER])).tick >= 1
        with pytest.raises(ValueError, match="closed"):
            c.server_info()


def test_stream_receivers_do_not_block_each_other(address):
    """A second receiver on one stream is refused at once (it would wait on
    the first while holding the GIL otherwise); a zero timeout polls."""
    import threading

    with uavsim.Client(address, transport="native") as c, c.create_session("intercept", num_worlds=1, seed=2) as s:
        ev, ic = s.join("evader"), s.join("interceptor")
        raw = c._stub.open_stream(c._metadata, 10.0)
        with pytest.raises(TimeoutError):
            raw.recv(0)
        with ev.stream() as st:
            st.send_reset(seed=1)  # waits for the interceptor
            got = []
            waiting = threading.Thread(target=lambda: got.append(st.recv(timeout=10)))
            waiting.start()
            time.sleep(0.3)
            with pytest.raises(RuntimeError, match="another thread"):
                st._pipe._stream.recv(0.1)
            ic.reset(seed=1)
            waiting.join(10)
            assert got and got[0].observations.shape == (1, 13)
        raw.close()


def test_transport_setting():
    with pytest.raises(ValueError, match="transport must be one of"):
        uavsim.Client("127.0.0.1:1", transport="carrier-pigeon", check=False)
    with pytest.raises(ValueError, match="no TLS"):
        uavsim.Client("127.0.0.1:1", transport="native", tls=True, check=False)


def test_transport_from_environment(address, monkeypatch):
    monkeypatch.setenv("UAVSIM_TRANSPORT", "native")
    with uavsim.Client(address) as c:
        assert c.transport == "native"
        assert c.server_info().protocol_version == "uavsim.v1"
    # The variable is a preference: a TLS client (which the native transport
    # cannot serve) stays on grpcio instead of failing.
    tls_client = uavsim.Client(address, tls=True, check=False)
    assert tls_client.transport == "grpcio"
    tls_client.close()
    monkeypatch.setenv("UAVSIM_TRANSPORT", "grpcio")
    with uavsim.Client(address) as c:
        assert c.transport == "grpcio"


def test_extension_rejects_bad_arguments():
    ch = uavsim_native.Channel("127.0.0.1:1")
    with pytest.raises(ValueError, match="timeout"):
        ch.unary("/uavsim.v1.Simulator/GetServerInfo", b"", -1.0)
    with pytest.raises(ValueError, match="metadata"):
        ch.unary("/uavsim.v1.Simulator/GetServerInfo", b"", 1.0, [("bad key\n", "v")])
    with pytest.raises(ValueError, match="path"):
        ch.unary("not a path", b"", 1.0)
    with pytest.raises(ValueError, match="TLS"):
        uavsim_native.Channel("https://example.invalid:443")
    # Values Duration cannot hold are errors, not panics.
    with pytest.raises(ValueError, match="timeout"):
        ch.unary("/uavsim.v1.Simulator/GetServerInfo", b"", 1e300)
    with pytest.raises(ValueError, match="connect_timeout"):
        uavsim_native.Channel("127.0.0.1:1", connect_timeout=float("inf"))
    with pytest.raises(uavsim_native.RpcFailure) as e:
        ch.unary("/uavsim.v1.Simulator/GetServerInfo", b"", 2.0)
    code, message, reason = e.value.args
    # No server answered, so there is no server reason either.
    assert code == grpc.StatusCode.UNAVAILABLE.value[0] and message and reason is None


def test_an_idle_client_keeps_its_connection_and_role(uavsim_server):
    """A server that pings every 0.5 s drops a connection that leaves a ping
    unanswered for 2 s, and with it the roles joined on it. A native client
    that makes no call for far longer still steps its session: unary calls
    drive their runtime on the calling thread, and between calls the
    extension's keeper thread drives it so that pings are answered."""
    args = ["--keepalive-interval", "0.5", "--keepalive-timeout", "2"]
    with ServerProcess(uavsim_server.binary, args=args) as srv:
        with uavsim.Client(srv.address, transport="native") as c:
            with c.create_session("fly_to_point", num_worlds=1, seed=4) as s:
                a = s.join("evader")
                a.reset()
                a.step(np.array([HOVER]))
                time.sleep(6)
                r = a.step(np.array([HOVER]))
                assert r.episode_steps.tolist() == [2]
                assert s.info().joined_roles == (uavsim.Role.EVADER,)


class _Interrupted(Exception):
    """What the test's SIGINT handler raises (KeyboardInterrupt stands for it)."""


@pytest.fixture
def sigint_after():
    """sigint_after(t): SIGINT this process after t seconds (as Ctrl-C does),
    with a handler that raises _Interrupted for the duration of the test, so
    a late signal fails the test instead of aborting the pytest session."""
    import os
    import signal
    import threading

    timers = []
    previous = signal.signal(signal.SIGINT, lambda *_: (_ for _ in ()).throw(_Interrupted()))

    def arm(seconds):
        t = threading.Timer(seconds, os.kill, (os.getpid(), signal.SIGINT))
        timers.append(t)
        t.start()

    yield arm
    for t in timers:
        t.join()
    signal.signal(signal.SIGINT, previous)


def _assert_interrupted(sigint_after, wait):
    """`wait` (a call that would block for 20 s) gives way to a SIGINT sent
    0.3 s in: the handler's exception comes out of it within 2 s. Without the
    signal checks the call would hold on until its deadline, and the handler
    would run only then."""
    sigint_after(0.3)
    t0 = time.monotonic()
    with pytest.raises(_Interrupted):
        wait()
    waited = time.monotonic() - t0
    assert waited < 2.0, waited


def test_ctrl_c_interrupts_a_blocked_call(address, sigint_after):
    """A native call waiting on the server (a two-agent reset whose partner
    never comes, deadline 20 s) gives way to Ctrl-C at once: the signal
    handler's exception within a second, the waiting reset withdrawn (the
    session's next tick works), and the client goes on working."""
    with uavsim.Client(address, transport="native") as c, c.create_session("intercept", num_worlds=1, seed=3) as s:
        ev = s.join("evader")
        _assert_interrupted(sigint_after, lambda: ev.reset(timeout=20.0))
        assert c.server_info().protocol_version == "uavsim.v1"
        with uavsim.Client(address) as other:
            ic = other.join(s.join_ticket, "interceptor")
            done = ic.reset_async(seed=9)
            obs, _ = ev.reset(seed=9, timeout=10)
            assert obs.shape == (1, 13) and done.result(timeout=10).observations.shape == (1, 13)


def test_ctrl_c_interrupts_a_stream_wait_and_loses_nothing(address, sigint_after):
    """Ctrl-C during a stream recv raises the handler's exception; the stream
    stays usable and the reply that was pending still arrives."""
    with uavsim.Client(address, transport="native") as c, c.create_session("intercept", num_worlds=1, seed=4) as s:
        ev, ic = s.join("evader"), s.join("interceptor")
        with ev.stream() as st:
            assert isinstance(st._pipe, NativePipe)
            st.send_reset(seed=5)  # waits for the interceptor
            _assert_interrupted(sigint_after, lambda: st.recv(timeout=20.0))
            ic.reset(seed=5)  # completes the tick
            obs, dt = st.recv(timeout=10)
            assert obs.shape == (1, 13) and np.isfinite(dt).all()


def test_a_signal_handler_may_close_the_stream(address):
    """A SIGINT handler that closes the stream being received on (as an env's
    cleanup does) runs without deadlocking; the receive then reports the
    closed stream."""
    import os
    import signal
    import threading

    with uavsim.Client(address, transport="native") as c, c.create_session("intercept", num_worlds=1, seed=6) as s:
        _ev, _ic = s.join("evader"), s.join("interceptor")
        raw = c._stub.open_stream(c._metadata, 10.0)
        closed = []

        def handler(*_):
            raw.close(0.1)
            closed.append(True)

        previous = signal.signal(signal.SIGINT, handler)
        try:
            threading.Timer(0.3, os.kill, (os.getpid(), signal.SIGINT)).start()
            t0 = time.monotonic()
            with pytest.raises(ValueError, match="closed"):
                raw.recv(20.0)
            assert closed and time.monotonic() - t0 < 2.0
        finally:
            signal.signal(signal.SIGINT, previous)
