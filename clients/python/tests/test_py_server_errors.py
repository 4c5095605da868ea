"""Server-side limits and two-agent barrier errors, on a server with tight limits."""

import threading
import time

import grpc
import numpy as np
import pytest

import uavsim
from uavsim.testing import HOVER, running_server


@pytest.fixture(scope="module")
def tight_server(uavsim_server):  # needs the binary the main fixture found
    with running_server(
        uavsim_server.binary, args=["--barrier-deadline", "1", "--max-sessions", "3", "--max-worlds", "8"]
    ) as srv:
        yield srv


def test_limits_give_resource_exhausted(tight_server):
    with uavsim.Client(tight_server.address) as c:
        lim = c.server_info().limits
        assert lim.max_worlds_per_session == 8 and lim.barrier_deadline_ms == 1000
        with pytest.raises(uavsim.ResourceExhausted) as e:
            c.create_session("fly_to_point", num_worlds=9)
        assert e.value.code is grpc.StatusCode.RESOURCE_EXHAUSTED and e.value.details
        sessions = [c.create_session("fly_to_point") for _ in range(3)]
        try:
            with pytest.raises(uavsim.ResourceExhausted):
                c.create_session("fly_to_point")
        finally:
            for s in sessions:
                s.close()


def test_barrier_deadline_then_retry(tight_server):
    with uavsim.Client(tight_server.address) as c, c.create_session("intercept", num_worlds=2, seed=1) as s:
        ev = s.join("evader")
        t0 = time.monotonic()
        with pytest.raises(uavsim.DeadlineExceeded) as e:
            ev.reset()  # the interceptor never comes
        assert 0.5 < time.monotonic() - t0 < 5.0
        assert isinstance(e.value, TimeoutError) and e.value.details
        # nothing advanced: both roles can now complete the tick
        ic = s.join("interceptor")
        r_ev, r_ic = uavsim.reset_together([ev, ic])
        assert r_ev.tick == r_ic.tick


def test_partner_leaving_aborts_the_waiting_agent(tight_server):
    with uavsim.Client(tight_server.address) as c, c.create_session("intercept", num_worlds=1, seed=1) as s:
        ev, ic = s.join("evader"), s.join("interceptor")
        uavsim.reset_together([ev, ic])
        fut = ev.step_async(np.array([HOVER]))
        time.sleep(0.5)  # let the first request reach the server
        ic.leave()
        with pytest.raises(uavsim.Aborted) as e:
            fut.result(timeout=10)
        assert e.value.code is grpc.StatusCode.ABORTED


def test_sending_twice_in_one_tick_fails(tight_server):
    with uavsim.Client(tight_server.address) as c, c.create_session("intercept", num_worlds=1, seed=1) as s:
        ev, ic = s.join("evader"), s.join("interceptor")
        uavsim.reset_together([ev, ic])
        first = ev.step_async(np.array([HOVER]))
        time.sleep(0.5)  # let the first request reach the server
        with pytest.raises(uavsim.FailedPrecondition):
            ev.step(np.array([HOVER]))
        second = ic.step_async(np.array([HOVER]))
        assert first.result(timeout=10).tick == second.result(timeout=10).tick


def test_closing_the_session_aborts_a_waiting_agent(tight_server):
    with uavsim.Client(tight_server.address) as c:
        s = c.create_session("intercept", num_worlds=1, seed=1)
        ev = s.join("evader")
        err = {}

        def wait():
            try:
                ev.reset()
            except uavsim.UavsimError as exc:
                err["e"] = exc

        t = threading.Thread(target=wait)
        t.start()
        time.sleep(0.5)  # let the first request reach the server
        s.close()
        t.join(timeout=10)
        assert isinstance(err.get("e"), (uavsim.Aborted, uavsim.NotFound)), err


def test_partner_wait_retries_the_barrier(tight_server):
    with uavsim.Client(tight_server.address) as c, c.create_session("intercept", num_worlds=1, seed=1) as s:
        ev, ic = s.join("evader"), s.join("interceptor")
        ev.partner_wait = 10.0
        late = threading.Timer(1.6, lambda: ic.reset())
        late.start()
        t0 = time.monotonic()
        res = ev.reset()  # the first barrier (1 s) expires, the retry meets the partner
        late.join()
        assert time.monotonic() - t0 > 1.0
        assert res.observations.shape == (1, 13)
