"""Packed-array codecs of the wire protocol (F64LE, U8, U32LE) and action validation.

Every array on the hot path travels as ``bytes`` of packed little-endian
values; they are decoded with :func:`numpy.frombuffer` (no per-element
loops) and copied once so that the arrays handed to users are writable and
never alias a protobuf buffer.
"""

from __future__ import annotations

import math

import grpc
import numpy as np

from .errors import Internal

__all__ = ["decode_f64", "decode_u8", "decode_u32", "encode_mask", "validate_actions"]

_F64 = np.dtype("<f8")
_U32 = np.dtype("<u4")


def _malformed(field: str, got: int, expected: int) -> Internal:
    return Internal(
        grpc.StatusCode.INTERNAL,
        f"malformed server response: {field} holds {got} values, expected {expected}",
    )


def decode_f64(data: bytes, shape: tuple, field: str) -> np.ndarray:
    """Decode F64LE bytes into a new native float64 array of ``shape``."""
    # math.prod, not np.prod: this runs several times per step, and numpy's
    # reduction machinery costs microseconds on a 2-element tuple.
    expected = math.prod(shape)
    if len(data) != expected * 8:
        raise _malformed(field, len(data) // 8, expected)
    return np.frombuffer(data, dtype=_F64).reshape(shape).astype(np.float64)


def decode_optional_f64(data: bytes, shape: tuple, field: str) -> np.ndarray | None:
    """Like :func:`decode_f64` but returns ``None`` for an empty field."""
    if not data:
        return None
    return decode_f64(data, shape, field)


def decode_u8(data: bytes, n: int, field: str) -> np.ndarray:
    """Decode U8 bytes into a new uint8 array of length ``n``."""
    if len(data) != n:
        raise _malformed(field, len(data), n)
    return np.frombuffer(data, dtype=np.uint8).copy()


def decode_bool(data: bytes, n: int, field: str) -> np.ndarray:
    """Decode a U8 0/1 field into a new bool array of length ``n``."""
    if len(data) != n:
        raise _malformed(field, len(data), n)
    # != 0 rather than a view as bool: any nonzero byte is true, and it is
    # a single pass that makes the new array.
    return np.frombuffer(data, dtype=np.uint8) != 0


def decode_u32(data: bytes, n: int, field: str) -> np.ndarray:
    """Decode U32LE bytes into a new native uint32 array of length ``n``.

    An empty field (an older server) decodes to zeros.
    """
    if not data:
        return np.zeros(n, dtype=np.uint32)
    if len(data) != n * 4:
        raise _malformed(field, len(data) // 4, n)
    return np.frombuffer(data, dtype=_U32).astype(np.uint32)


def encode_mask(mask, num_worlds: int) -> bytes:
    """Encode a reset mask (``None`` = every world, else N booleans) as U8 bytes.

    Raises:
        ValueError: when the mask does not have one entry per world.
    """
    if mask is None:
        return b""
    m = np.asarray(mask)
    if m.shape != (num_worlds,):
        raise ValueError(f"mask must have shape ({num_worlds},) (one flag per world), got {m.shape}")
    return (m != 0).astype(np.uint8).tobytes()


def validate_actions(actions, num_worlds: int, action_size: int = 2, clip: bool = False) -> np.ndarray:
    """Check an action batch and return it as a C-contiguous little-endian float64 array.

    ``actions`` must have shape ``(num_worlds, action_size)`` (or
    ``(action_size,)`` when there is a single world), be finite and lie in
    [0, 1]. With ``clip=True`` finite values outside [0, 1] are clipped to
    the interval instead of rejected (non-finite values are still errors).

    Raises:
        ValueError: naming the first offending entry, e.g.
            ``"actions[3, 1]: 1.5 is outside [0, 1]"``.
    """
    try:
        a = np.asarray(actions, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"actions must be a numeric array of shape ({num_worlds}, {action_size}): {exc}") from None
    if a.shape == (action_size,) and num_worlds == 1:
        a = a.reshape(1, action_size)
    if a.shape != (num_worlds, action_size):
        raise ValueError(f"actions must have shape ({num_worlds}, {action_size}) (worlds x (a1, a2)), got {a.shape}")
    if a.size:
        # The common case in two reductions: NaN makes both comparisons
        # false and an infinity fails one, so anything bad takes the slow
        # path below, which finds the offending entry.
        lo, hi = a.min(), a.max()
        if lo >= 0.0 and hi <= 1.0:
            return a if a.flags.c_contiguous and a.dtype == _F64 else np.ascontiguousarray(a, dtype=_F64)
    finite = np.isfinite(a)
    if not finite.all():
        i, j = np.argwhere(~finite)[0]
        raise ValueError(f"actions[{i}, {j}]: {float(a[i, j])} is not finite")
    if clip:
        a = np.clip(a, 0.0, 1.0)
    else:
        bad = (a < 0.0) | (a > 1.0)
        if bad.any():
            i, j = np.argwhere(bad)[0]
            raise ValueError(
                f"actions[{i}, {j}]: {float(a[i, j])!r} is outside [0, 1] (join with clip=True, or make the env with clip_actions=True, to clip instead)"
            )
    return np.ascontiguousarray(a, dtype=_F64)
