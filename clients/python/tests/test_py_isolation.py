"""Session credentials: the session id names a session, its join ticket
(``"<session_id>:<join_secret>"``) lets another client join, and only the
owner token (kept by the creating client) closes it. ListSessions pages.
"""

import grpc
import numpy as np
import pytest

import uavsim
from uavsim._proto.uavsim.v1 import uavsim_pb2 as pb
from uavsim._proto.uavsim.v1 import uavsim_pb2_grpc as pb_grpc
from uavsim.testing import running_server

HOVER = [0.6, 0.6]


def intercept(client, **kw):
    return client.create_session("intercept", num_worlds=1, seed=7, label="isolation", **kw)


def test_create_returns_credentials_and_a_ticket(client):
    with intercept(client) as s:
        assert s.owner_token and s.join_secret and s.owner_token != s.join_secret
        assert ":" not in s.session_id
        assert s.join_ticket == f"{s.session_id}:{s.join_secret}"
        assert uavsim.parse_join_ticket(s.join_ticket) == (s.session_id, s.join_secret)
        assert uavsim.parse_join_ticket(s.session_id) == (s.session_id, None)
        assert client.join_ticket(s.session_id) == s.join_ticket
        assert client.owner_token(s.session_id) == s.owner_token
        # Two sessions never share credentials.
        with intercept(client) as t:
            assert {t.owner_token, t.join_secret}.isdisjoint({s.owner_token, s.join_secret})
    with pytest.raises(ValueError):
        uavsim.parse_join_ticket(f"{s.session_id}:")
    with pytest.raises(ValueError):
        uavsim.parse_join_ticket(":secret")


def test_the_creating_client_joins_and_closes_by_bare_id(client):
    s = intercept(client)
    ev = client.join(s.session_id, "evader")
    ic = s.join("interceptor")
    res = uavsim.reset_together([ev, ic], seed=1)
    assert res[0].observations.shape == (1, 13)
    ev.leave()
    ic.leave()
    client.close_session(s.session_id)
    with pytest.raises(uavsim.NotFound):
        client.get_session(s.session_id)


def test_another_client_needs_the_ticket_to_join(client, address):
    with intercept(client) as s, uavsim.Client(address) as other:
        with pytest.raises(uavsim.PermissionDenied) as e:
            other.join(s.session_id, "interceptor")
        assert e.value.code == grpc.StatusCode.PERMISSION_DENIED
        assert isinstance(e.value, PermissionError)
        with pytest.raises(uavsim.PermissionDenied):
            other.join(f"{s.session_id}:not-the-secret", "interceptor")
        # A failed ticket is not remembered, and the role is still free.
        assert other.join_ticket(s.session_id) is None
        assert uavsim.Role.INTERCEPTOR not in s.info().joined_roles
        ic = other.join(s.join_ticket, "interceptor")
        ev = s.join("evader")
        futs = [ev.reset_async(seed=3), ic.reset_async(seed=3)]
        assert all(f.result(timeout=30).observations.shape == (1, 13) for f in futs)
        futs = [ev.step_async(np.array([HOVER])), ic.step_async(np.array([HOVER]))]
        assert len({f.result(timeout=30).tick for f in futs}) == 1
        # Having joined with the ticket, that client may hand it on.
        assert other.join_ticket(s.session_id) == s.join_ticket
        ic.leave()
        ev.leave()


def test_a_session_handle_from_a_ticket_joins(client, address):
    with intercept(client) as s, uavsim.Client(address) as other:
        handle = other.session(s.join_ticket)
        assert handle.session_id == s.session_id and not handle.owned
        assert handle.join_ticket == s.join_ticket and handle.owner_token is None
        agent = handle.join("interceptor")
        assert agent.session_id == s.session_id
        agent.leave()
        with pytest.raises(uavsim.PermissionDenied):
            other.session(s.session_id + ":wrong").join("interceptor")


def test_only_the_owner_token_closes(client, address):
    with intercept(client) as s, uavsim.Client(address) as other:
        with pytest.raises(uavsim.PermissionDenied):
            other.close_session(s.session_id)
        with pytest.raises(uavsim.PermissionDenied):
            other.close_session(s.join_ticket)  # a ticket cannot close
        with pytest.raises(uavsim.PermissionDenied):
            other.close_session(s.session_id, owner_token=s.join_secret)
        with pytest.raises(uavsim.PermissionDenied):
            other.session(s.join_ticket).close()
        # Joining with the ticket gives no right to close either.
        agent = other.join(s.join_ticket, "interceptor")
        with pytest.raises(uavsim.PermissionDenied):
            other.close_session(s.session_id)
        agent.leave()
        assert client.get_session(s.session_id).session_id == s.session_id  # still alive
        # The owner token works from any client.
        other.close_session(s.session_id, owner_token=s.owner_token)
        with pytest.raises(uavsim.NotFound):
            client.get_session(s.session_id)


def test_the_server_checks_raw_requests(client, address):
    """Without the client's bookkeeping: an empty or wrong credential is
    PERMISSION_DENIED on JoinSession and CloseSession."""
    stub = pb_grpc.SimulatorStub(client._channel)
    with intercept(client) as s:

        def denied(rpc, req):
            with pytest.raises(grpc.RpcError) as e:
                rpc(req, timeout=10)
            assert e.value.code() == grpc.StatusCode.PERMISSION_DENIED, e.value

        denied(stub.JoinSession, pb.JoinSessionRequest(session_id=s.session_id, role=pb.ROLE_EVADER))
        denied(stub.JoinSession, pb.JoinSessionRequest(session_id=s.session_id, role=pb.ROLE_EVADER, credential="x"))
        denied(stub.CloseSession, pb.CloseSessionRequest(session_id=s.session_id))
        denied(stub.CloseSession, pb.CloseSessionRequest(session_id=s.session_id, owner_token=s.join_secret))
        for cred in (s.owner_token, s.join_secret):
            r = stub.JoinSession(
                pb.JoinSessionRequest(session_id=s.session_id, role=pb.ROLE_EVADER, credential=cred), timeout=10
            )
            stub.LeaveSession(pb.LeaveSessionRequest(session_id=s.session_id, agent_id=r.agent_id), timeout=10)


def test_list_sessions_follows_pages():
    """250 sessions come back over pages of 100 (the default), and over other
    page sizes; a page size above 1000 is refused. A server of its own, so
    that no other test's sessions are listed."""
    with running_server() as srv, uavsim.Client(srv.address) as c:
        made = [c.create_session("fly_to_point", num_worlds=1, seed=i, label=f"page-{i}") for i in range(250)]
        ids = {s.session_id for s in made}
        assert len(ids) == 250
        listed = c.list_sessions()
        assert len(listed) == 250 and {s.session_id for s in listed} == ids
        stub = pb_grpc.SimulatorStub(c._channel)
        first = stub.ListSessions(pb.ListSessionsRequest(), timeout=10)
        assert len(first.sessions) == 100 and first.next_page_token
        pages = [first]
        while pages[-1].next_page_token:
            pages.append(stub.ListSessions(pb.ListSessionsRequest(page_token=pages[-1].next_page_token), timeout=10))
        assert [len(p.sessions) for p in pages] == [100, 100, 50]
        for size in (7, 1000):
            got = [s.session_id for s in c.list_sessions(page_size=size)]
            assert len(got) == 250 and set(got) == ids
        with pytest.raises(uavsim.InvalidArgument):
            c.list_sessions(page_size=1001)
        for s in made[:150]:
            s.close()
        assert {s.session_id for s in c.list_sessions()} == {s.session_id for s in made[150:]}


def test_tenants_list_their_own_and_an_admin_all(tmp_path):
    """Each bearer token is a tenant: it lists (and closes) only its own
    sessions, a ticket still crosses tenants, and an admin token lists every
    session and closes any without its owner token."""
    tenants = tmp_path / "tenants"
    tenants.write_text("alice tok-alice\nbob tok-bob\n")
    args = ["--tenants-file", str(tenants), "--admin-token", "tok-admin"]
    with (
        running_server(token="tok-default", args=args) as srv,
        uavsim.Client(srv.address, token="tok-alice") as alice,
        uavsim.Client(srv.address, token="tok-bob") as bob,
        uavsim.Client(srv.address, token="tok-admin") as admin,
    ):
        a = intercept(alice)
        b = bob.create_session("fly_to_point", num_worlds=1, seed=1)
        assert [s.session_id for s in alice.list_sessions()] == [a.session_id]
        assert [s.session_id for s in bob.list_sessions()] == [b.session_id]
        assert {s.session_id for s in admin.list_sessions()} == {a.session_id, b.session_id}
        with pytest.raises(uavsim.PermissionDenied):
            bob.close_session(a.session_id)
        agent = bob.join(a.join_ticket, "interceptor")
        agent.leave()
        admin.close_session(b.session_id)
        with pytest.raises(uavsim.NotFound):
            bob.get_session(b.session_id)
        a.close()
        assert admin.list_sessions() == []
