"""Closing a native client frees both of its connections (unary calls and streams) at once,
not when Python collects it: a server at its connection limit then takes the next client."""

import time

import numpy as np

import uavsim
from uavsim.testing import HOVER, ServerProcess


def _client_that_calls_and_streams(address: str, seconds: float = 10.0) -> uavsim.Client:
    """A native client that has made a unary call and a stream step (its two
    connections), retried while the server refuses a connection over its limit."""
    deadline = time.monotonic() + seconds
    while True:
        client = None
        try:
            client = uavsim.Client(address, transport="native", timeout=5)  # its first call
            with client.create_session("fly_to_point", num_worlds=1, seed=8) as s:
                agent = s.join("evader")
                agent.reset()
                with agent.stream() as st:
                    assert st.step(np.array([HOVER])).tick == 2
            return client
        except uavsim.Unavailable:
            if client is not None:
                client.close()
            assert time.monotonic() < deadline, "no connection came free"
            time.sleep(0.1)


def test_closing_frees_the_stream_connection(uavsim_server):
    # Two connections: exactly one native client's unary and streams pair
    # (the start-up probe's connection closes first).
    with ServerProcess(uavsim_server.binary, args=["--max-connections", "2"]) as srv:
        first = _client_that_calls_and_streams(srv.address)
        first.close()  # `first` stays referenced: only close() can free its connections
        second = _client_that_calls_and_streams(srv.address)
        second.close()
        assert first.transport == second.transport == "native"
