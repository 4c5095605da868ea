"""Errors carry the server's machine-readable reason, on both transports,
and the client decides "barrier timeout" from it alone."""

import time

import pytest

import uavsim
from uavsim._proto.uavsim.v1 import uavsim_pb2 as pb
from uavsim.client import TRANSPORTS
from uavsim.testing import running_server


@pytest.mark.parametrize("transport", TRANSPORTS)
def test_reasons_from_a_real_server(uavsim_server, transport):
    with running_server(uavsim_server.binary, args=["--barrier-deadline", "0.3"]) as srv:
        with uavsim.Client(srv.address, transport=transport) as c:
            s = c.create_session("intercept", num_worlds=1, seed=1)
            ev = s.join("evader")
            with pytest.raises(uavsim.AlreadyExists) as e:
                s.join("evader")
            assert e.value.reason == "ROLE_TAKEN"
            t0 = time.monotonic()
            with pytest.raises(uavsim.DeadlineExceeded) as e:
                c._call("Reset", pb.ResetRequest(session_id=s.session_id, agent_id=ev.agent_id))
            assert e.value.reason == "BARRIER_TIMEOUT" and e.value.barrier
            assert time.monotonic() - t0 < 5
            with pytest.raises(uavsim.InvalidArgument) as e:
                c.create_session("fly_to_point", num_worlds=1, settings={"l_stop": 5000})
            assert e.value.reason == "INVALID_SETTING"
            with pytest.raises(uavsim.NotFound) as e:
                c.get_session("s-none")
            assert e.value.reason == "SESSION_NOT_FOUND"
