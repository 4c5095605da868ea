"""Shared fixtures: a real uavsim server started once per test session.

The server binary comes from ``UAVSIM_SERVER_BIN`` or ``target/{release,debug}/uavsim-server``
(see :mod:`uavsim.testing`); tests that need it fail with a clear message when it is missing.
"""

import pytest

import uavsim
from uavsim.testing import uavsim_server  # noqa: F401  (session-scoped fixture)


@pytest.fixture
def address(uavsim_server):  # noqa: F811
    """The running server's ``host:port``."""
    return uavsim_server.address


@pytest.fixture
def client(address):
    """A connected :class:`uavsim.Client`."""
    with uavsim.Client(address) as c:
        yield c
