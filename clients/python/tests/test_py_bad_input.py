"""The bad-input suite from Python: every field of every request with
invalid values, sent through the raw generated stubs (so that the client's
own validation does not catch them first) and through the typed client with
``validate=False``. Each gets its specific status code, and the session
still steps afterwards with nothing advanced."""

import math
import struct

import grpc
import numpy as np
import pytest

import uavsim
from uavsim._proto.uavsim.v1 import uavsim_pb2 as pb
from uavsim._proto.uavsim.v1 import uavsim_pb2_grpc as pb_grpc

N = 3
IA = grpc.StatusCode.INVALID_ARGUMENT
NF = grpc.StatusCode.NOT_FOUND
RE = grpc.StatusCode.RESOURCE_EXHAUSTED
AE = grpc.StatusCode.ALREADY_EXISTS


def f64(values):
    return struct.pack(f"<{len(values)}d", *values)


@pytest.fixture
def stub(address):
    ch = grpc.insecure_channel(
        address, options=[("grpc.max_send_message_length", -1), ("grpc.max_receive_message_length", -1)]
    )
    yield pb_grpc.SimulatorStub(ch)
    ch.close()


class Probe:
    """A ready single-agent session; :meth:`alive` checks it still steps as the next tick."""

    def __init__(self, stub):
        self.stub = stub
        created = stub.CreateSession(pb.CreateSessionRequest(scenario=pb.SCENARIO_FLY_TO_POINT, num_worlds=N, seed=5))
        self.s, self.owner = created.session_id, created.owner_token
        self.a = stub.JoinSession(
            pb.JoinSessionRequest(session_id=self.s, role=pb.ROLE_EVADER, credential=self.owner)
        ).agent_id
        self.tick = stub.Reset(pb.ResetRequest(session_id=self.s, agent_id=self.a)).tick

    def alive(self, after):
        r = self.stub.Step(pb.StepRequest(session_id=self.s, agent_id=self.a, actions=f64([0.5] * 2 * N)))
        assert r.tick == self.tick + 1, f"a rejected request advanced the session ({after})"
        self.tick = r.tick


def expect(code, call, *args, what=""):
    with pytest.raises(grpc.RpcError) as e:
        call(*args, timeout=10)
    assert e.value.code() == code, f"{what}: {e.value.code()} {e.value.details()}"
    assert len(e.value.details() or "") < 1200, f"{what}: a huge status message"


CREATE_CASES = [
    ("scenario 0", dict(scenario=0), IA),
    ("scenario 99", dict(scenario=99), IA),
    ("scenario -1", dict(scenario=-1), IA),
    ("num_worlds 0", dict(num_worlds=0), IA),
    ("num_worlds u32 max", dict(num_worlds=2**32 - 1), RE),
    ("autoreset 9", dict(autoreset=9), IA),
    ("autoreset -1", dict(autoreset=-1), IA),
    ("observation_scaling 9", dict(observation_scaling=9), IA),
    ("agent_roles [0]", dict(agent_roles=[0]), IA),
    ("agent_roles [7]", dict(agent_roles=[7]), IA),
    ("agent_roles [interceptor]", dict(agent_roles=[pb.ROLE_INTERCEPTOR]), IA),
    ("settings unknown", dict(settings={"no.such": "1"}), IA),
    ("settings NaN", dict(settings={"dt_min.v_max": "NaN"}), IA),
    ("settings inf", dict(settings={"dt_min.v_max": "1e999"}), IA),
    ("settings negative", dict(settings={"dt_min.v_max": "-3"}), IA),
    ("settings huge value", dict(settings={"dt_min.v_max": "9" * (1 << 20)}), IA),
    ("settings 1000 entries", dict(settings={f"k{i}": "1" for i in range(1000)}), IA),
    ("label 2 KiB", dict(label="x" * 2048), IA),
]


@pytest.mark.parametrize("what,fields,code", CREATE_CASES, ids=[c[0] for c in CREATE_CASES])
def test_create_session_fields(stub, what, fields, code):
    p = Probe(stub)
    req = dict(scenario=pb.SCENARIO_FLY_TO_POINT, num_worlds=2, seed=0)
    req.update(fields)
    expect(code, stub.CreateSession, pb.CreateSessionRequest(**req), what=what)
    p.alive(what)


def test_ids_of_every_request(stub):
    p = Probe(stub)
    for sid, code in [("", IA), ("nope", NF), ("s" * (1 << 20), NF)]:
        w = f"session id of {len(sid)} bytes"
        expect(code, stub.GetSession, pb.GetSessionRequest(session_id=sid), what=w)
        expect(code, stub.CloseSession, pb.CloseSessionRequest(session_id=sid), what=w)
        expect(code, stub.JoinSession, pb.JoinSessionRequest(session_id=sid, role=pb.ROLE_EVADER), what=w)
        expect(code, stub.LeaveSession, pb.LeaveSessionRequest(session_id=sid, agent_id=p.a), what=w)
        expect(code, stub.Reset, pb.ResetRequest(session_id=sid, agent_id=p.a), what=w)
        expect(code, stub.Step, pb.StepRequest(session_id=sid, agent_id=p.a, actions=f64([0.5] * 2 * N)), what=w)
        p.alive(w)
    for aid, code in [("", IA), ("a0-nobody", NF), ("a" * (1 << 20), NF)]:
        w = f"agent id of {len(aid)} bytes"
        expect(code, stub.Reset, pb.ResetRequest(session_id=p.s, agent_id=aid), what=w)
        expect(code, stub.Step, pb.StepRequest(session_id=p.s, agent_id=aid, actions=f64([0.5] * 2 * N)), what=w)
        expect(code, stub.LeaveSession, pb.LeaveSessionRequest(session_id=p.s, agent_id=aid), what=w)
        p.alive(w)
    for role, code in [(0, IA), (3, IA), (-1, IA), (pb.ROLE_INTERCEPTOR, IA), (pb.ROLE_EVADER, AE)]:
        expect(
            code,
            stub.JoinSession,
            pb.JoinSessionRequest(session_id=p.s, role=role, credential=p.owner),
            what=f"role {role}",
        )
        p.alive(f"role {role}")


BAD_ACTIONS = [
    ("empty", b""),
    ("one byte", b"\x00"),
    ("one value short", f64([0.5] * (2 * N - 1))),
    ("one value more", f64([0.5] * (2 * N + 1))),
    ("N x 13", f64([0.5] * (13 * N))),
] + [
    (f"value {v!r}", f64([0.5] * (2 * N - 1) + [v]))
    for v in [math.nan, math.inf, -math.inf, -1.0, -1e-300, 1.0000001, 1e308, -1e308]
]


def test_step_actions_and_masks(stub):
    p = Probe(stub)
    for what, actions in BAD_ACTIONS:
        expect(IA, stub.Step, pb.StepRequest(session_id=p.s, agent_id=p.a, actions=actions), what=what)
        p.alive(what)
    for mask in [bytes([1] * (N - 1)), bytes([1] * (N + 1)), bytes([2] * N), bytes([0, 1, 255])]:
        expect(IA, stub.Reset, pb.ResetRequest(session_id=p.s, agent_id=p.a, mask=mask), what=f"mask {mask[:4]!r}")
        p.alive(f"mask {mask[:4]!r}")
    # Valid extremes: exact bounds, -0.0, a subnormal; any u64 seed.
    for edge in [[0.0] * 2 * N, [1.0] * 2 * N, [-0.0] + [0.5] * (2 * N - 1), [5e-324] + [0.5] * (2 * N - 1)]:
        p.tick = stub.Step(pb.StepRequest(session_id=p.s, agent_id=p.a, actions=f64(edge))).tick
    p.tick = stub.Reset(pb.ResetRequest(session_id=p.s, agent_id=p.a, mask=bytes(N), seed=2**64 - 1)).tick
    p.alive("valid extremes")


def test_stream_rejections_keep_the_stream_open(stub):
    p = Probe(stub)
    nan = f64([0.5, math.nan] + [0.5] * (2 * N - 2))
    reqs = [
        pb.StreamRequest(request_id=1),
        pb.StreamRequest(request_id=2, step=pb.StepRequest(session_id=p.s, agent_id=p.a, actions=nan)),
        pb.StreamRequest(request_id=3, step=pb.StepRequest(session_id=p.s, agent_id="", actions=nan)),
        pb.StreamRequest(request_id=4, reset=pb.ResetRequest(session_id="nope", agent_id=p.a)),
        pb.StreamRequest(request_id=5, step=pb.StepRequest(session_id=p.s, agent_id=p.a, actions=f64([0.5] * 2 * N))),
    ]
    out = list(stub.StepStream(iter(reqs), timeout=10))
    assert [r.request_id for r in out] == [1, 2, 3, 4, 5]
    assert [r.error.code for r in out[:4]] == [3, 3, 3, 5]
    assert out[4].WhichOneof("kind") == "step"
    p.tick = out[4].step.tick
    p.alive("stream rejections")


def test_typed_client_raises_the_matching_exceptions(client):
    with pytest.raises(uavsim.InvalidArgument):
        client.create_session("fly_to_point", num_worlds=0)
    with pytest.raises(uavsim.ResourceExhausted):
        client.create_session("fly_to_point", num_worlds=2**32 - 1)
    with pytest.raises(uavsim.InvalidArgument):
        client.create_session("fly_to_point", settings={"dt_min.v_max": float("nan")})
    with client.create_session("fly_to_point", num_worlds=N, seed=1) as s:
        agent = s.join("evader")
        agent.reset()
        bad = np.full((N, 2), 0.5)
        bad[1, 0] = np.nan
        with pytest.raises(uavsim.InvalidArgument) as e:
            agent.step(bad, validate=False)
        assert "actions[2]" in e.value.details
        with pytest.raises(ValueError):
            agent.step(bad)  # caught by the client before sending
        with pytest.raises(uavsim.AlreadyExists):
            s.join("evader")
        assert agent.step(np.full((N, 2), 0.5)).observations.shape == (N, 13)
