"""Client-side pieces that need no server: action validation, codecs, errors, enums."""

import grpc
import numpy as np
import pytest

import uavsim
from uavsim import _codec
from uavsim.errors import error_for_code, status_code_from_int


def test_valid_actions_pass_as_little_endian_f64():
    a = _codec.validate_actions([[0.0, 1.0], [0.5, 0.25]], 2)
    assert a.dtype == np.dtype("<f8") and a.shape == (2, 2) and a.flags.c_contiguous
    assert np.frombuffer(a.tobytes(), "<f8").tolist() == [0.0, 1.0, 0.5, 0.25]


def test_single_world_accepts_flat_action():
    assert _codec.validate_actions([0.2, 0.3], 1).shape == (1, 2)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_action_raises_value_error(bad):
    a = np.full((3, 2), 0.5)
    a[2, 1] = bad
    with pytest.raises(ValueError, match=r"actions\[2, 1\]: .* is not finite"):
        _codec.validate_actions(a, 3)
    # clipping never hides non-finite values
    with pytest.raises(ValueError, match="not finite"):
        _codec.validate_actions(a, 3, clip=True)


def test_out_of_range_action_raises_unless_clipped():
    a = np.array([[0.5, 1.5], [-0.1, 0.5]])
    with pytest.raises(ValueError, match=r"actions\[0, 1\]: 1.5 is outside \[0, 1\]"):
        _codec.validate_actions(a, 2)
    clipped = _codec.validate_actions(a, 2, clip=True)
    assert clipped.tolist() == [[0.5, 1.0], [0.0, 0.5]]


def test_wrong_shape_raises():
    with pytest.raises(ValueError, match=r"shape \(4, 2\)"):
        _codec.validate_actions(np.zeros((4, 3)), 4)
    with pytest.raises(ValueError, match="numeric"):
        _codec.validate_actions([["a", "b"]], 1)


def test_decoders_use_packed_little_endian():
    obs = np.arange(26, dtype="<f8")
    out = _codec.decode_f64(obs.tobytes(), (2, 13), "observations")
    assert out.shape == (2, 13) and out.flags.writeable and out[1, 12] == 25.0
    assert _codec.decode_u32(np.array([7, 2**31], "<u4").tobytes(), 2, "s").tolist() == [7, 2**31]
    assert _codec.decode_bool(b"\x00\x01", 2, "t").tolist() == [False, True]
    with pytest.raises(uavsim.Internal, match="holds 3 values, expected 26"):
        _codec.decode_f64(obs[:3].tobytes(), (2, 13), "observations")
    assert _codec.encode_mask([True, False, True], 3) == b"\x01\x00\x01"
    assert _codec.encode_mask(None, 3) == b""
    with pytest.raises(ValueError, match="mask"):
        _codec.encode_mask([True], 3)


def test_error_hierarchy_maps_status_codes():
    cases = {
        grpc.StatusCode.INVALID_ARGUMENT: (uavsim.InvalidArgument, ValueError),
        grpc.StatusCode.NOT_FOUND: (uavsim.NotFound, LookupError),
        grpc.StatusCode.ALREADY_EXISTS: (uavsim.AlreadyExists, uavsim.UavsimError),
        grpc.StatusCode.FAILED_PRECONDITION: (uavsim.FailedPrecondition, uavsim.UavsimError),
        grpc.StatusCode.RESOURCE_EXHAUSTED: (uavsim.ResourceExhausted, uavsim.UavsimError),
        grpc.StatusCode.DEADLINE_EXCEEDED: (uavsim.DeadlineExceeded, TimeoutError),
        grpc.StatusCode.ABORTED: (uavsim.Aborted, uavsim.UavsimError),
        grpc.StatusCode.UNAVAILABLE: (uavsim.Unavailable, ConnectionError),
    }
    for code, (cls, base) in cases.items():
        err = error_for_code(code, "field: message", "Step")
        assert type(err) is cls and isinstance(err, base) and isinstance(err, uavsim.UavsimError)
        assert err.code is code and err.details == "field: message"
        assert "field: message" in str(err) and code.name in str(err)
    assert status_code_from_int(3) is grpc.StatusCode.INVALID_ARGUMENT
    assert status_code_from_int(5) is grpc.StatusCode.NOT_FOUND


def test_enum_parsing():
    assert uavsim.Scenario.parse("fly_to_point") is uavsim.Scenario.FLY_TO_POINT
    assert uavsim.Scenario.parse("SCENARIO_INTERCEPT") is uavsim.Scenario.INTERCEPT
    assert uavsim.Role.parse(2) is uavsim.Role.INTERCEPTOR
    assert uavsim.AutoresetMode.parse("same-step") is uavsim.AutoresetMode.SAME_STEP
    assert uavsim.Outcome(7) is uavsim.Outcome.TIME_LIMIT
    with pytest.raises(ValueError, match="expected one of"):
        uavsim.Role.parse("pilot")


def test_dead_server_raises_unavailable_quickly():
    import time

    from uavsim.testing import free_port

    port = free_port()
    t0 = time.monotonic()
    with pytest.raises(uavsim.Unavailable) as info:
        uavsim.Client(f"127.0.0.1:{port}", connect_timeout=5.0)
    assert time.monotonic() - t0 < 3.0
    assert info.value.code is grpc.StatusCode.UNAVAILABLE
    assert f"127.0.0.1:{port}" in str(info.value) and "is it running" in str(info.value)
