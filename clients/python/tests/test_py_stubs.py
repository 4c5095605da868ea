"""The committed protobuf/gRPC stubs must match a fresh generation from proto/."""

import importlib.util
import sys
from pathlib import Path

import pytest

TOOLS = Path(__file__).resolve().parents[1] / "tools" / "gen_stubs.py"


def _gen_module():
    spec = importlib.util.spec_from_file_location("uavsim_gen_stubs", TOOLS)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


def test_committed_stubs_are_fresh(tmp_path):
    gen = _gen_module()
    if not (gen.PROTO_ROOT / gen.PROTO_FILE).is_file():
        pytest.fail(f"proto file missing: {gen.PROTO_ROOT / gen.PROTO_FILE}")
    gen.generate(tmp_path)
    diffs = gen.diff_against(gen.STUB_ROOT, tmp_path)
    assert not diffs, (
        "committed stubs are stale; run `python clients/python/tools/gen_stubs.py`:\n" + "".join(diffs)[:4000]
    )


def test_freshness_check_detects_a_change(tmp_path):
    """The comparison itself must be able to fail."""
    gen = _gen_module()
    gen.generate(tmp_path / "a")
    gen.generate(tmp_path / "b")
    assert gen.diff_against(tmp_path / "a", tmp_path / "b") == []
    target = tmp_path / "a" / "uavsim" / "v1" / "uavsim_pb2.py"
    target.write_text(target.read_text() + "\n# edited\n")
    assert len(gen.diff_against(tmp_path / "a", tmp_path / "b")) == 1


def test_stub_imports_are_package_relative():
    from uavsim._proto.uavsim.v1 import uavsim_pb2, uavsim_pb2_grpc

    text = Path(uavsim_pb2_grpc.__file__).read_text()
    assert "from uavsim.v1 import" not in text
    assert "from . import uavsim_pb2" in text
    assert uavsim_pb2.StepRequest.__module__ == "uavsim._proto.uavsim.v1.uavsim_pb2"
    assert Path(uavsim_pb2.__file__).with_suffix(".pyi").is_file()
    assert hasattr(uavsim_pb2_grpc, "SimulatorStub")
