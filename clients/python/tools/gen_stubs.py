#!/usr/bin/env python3
"""Regenerate the gRPC/protobuf stubs of the ``uavsim`` Python package.

The stubs are generated from ``proto/uavsim/v1/uavsim.proto`` (the single
source of truth of the wire protocol) with ``grpcio-tools`` and committed
under ``clients/python/src/uavsim/_proto/uavsim/v1/``:

* ``uavsim_pb2.py`` and ``uavsim_pb2.pyi`` (messages, with type stubs),
* ``uavsim_pb2_grpc.py`` (the ``SimulatorStub`` client and servicer).

protoc writes absolute imports (``from uavsim.v1 import uavsim_pb2``) that
would not resolve inside the installed package (``uavsim`` is the package
itself, and the stubs live in ``uavsim._proto.uavsim.v1``), so they are
rewritten to package-relative imports, and the module name baked into the
message classes is set to the real module path (so messages pickle).

Usage::

    python clients/python/tools/gen_stubs.py          # regenerate in place
    python clients/python/tools/gen_stubs.py --check  # exit 1 if stale

The test ``clients/python/tests/test_py_stubs.py`` runs the generator into a
temporary directory and fails when the committed stubs differ.
"""

from __future__ import annotations

import argparse
import difflib
import re
import sys
import tempfile
from pathlib import Path

#: ``clients/python`` (the package root, where ``pyproject.toml`` lives).
PACKAGE_ROOT = Path(__file__).resolve().parents[1]
#: The repository root (holds ``proto/``).
REPO_ROOT = PACKAGE_ROOT.parents[1]
#: Where the ``.proto`` files live; ``uavsim/v1/uavsim.proto`` inside it.
PROTO_ROOT = REPO_ROOT / "proto"
#: The proto file, relative to :data:`PROTO_ROOT`.
PROTO_FILE = "uavsim/v1/uavsim.proto"
#: Where the committed stubs live (the import root of the generated tree).
STUB_ROOT = PACKAGE_ROOT / "src" / "uavsim" / "_proto"
#: The Python package of the generated modules once installed.
STUB_PACKAGE = "uavsim._proto.uavsim.v1"
#: Files of the generated tree, relative to the stub root.
GENERATED_FILES = (
    "__init__.py",
    "uavsim/__init__.py",
    "uavsim/v1/__init__.py",
    "uavsim/v1/uavsim_pb2.py",
    "uavsim/v1/uavsim_pb2.pyi",
    "uavsim/v1/uavsim_pb2_grpc.py",
)

_INIT_TEXT = {
    "__init__.py": '"""Generated protobuf/gRPC stubs of the uavsim protocol (see tools/gen_stubs.py)."""\n',
    "uavsim/__init__.py": '"""Generated stubs: the ``uavsim`` proto package."""\n',
    "uavsim/v1/__init__.py": '"""Generated stubs of ``uavsim.v1`` (``proto/uavsim/v1/uavsim.proto``)."""\n',
}

_HEADER = "# Regenerate with clients/python/tools/gen_stubs.py (imports rewritten to be package-relative).\n"


def _rewrite(name: str, text: str) -> str:
    """Rewrite protoc's absolute imports of ``uavsim.v1`` to relative ones."""
    text = re.sub(r"^from uavsim\.v1 import (\w+)", r"from . import \1", text, flags=re.M)
    text = re.sub(r"^import uavsim\.v1\.(\w+) as (\w+)", r"from . import \1 as \2", text, flags=re.M)
    text = text.replace("'uavsim.v1.uavsim_pb2'", f"'{STUB_PACKAGE}.uavsim_pb2'")
    if re.search(r"^\s*(from|import) uavsim\.v1\b", text, flags=re.M):
        raise RuntimeError(f"{name}: an absolute uavsim.v1 import was left unrewritten")
    return _HEADER + text


def generate(out_root: Path, proto_root: Path = PROTO_ROOT) -> list[Path]:
    """Generate the stub tree into ``out_root`` and return the files written.

    ``out_root`` plays the role of ``src/uavsim/_proto``: the modules land in
    ``out_root/uavsim/v1/``.
    """
    from importlib import resources

    from grpc_tools import protoc

    out_root = Path(out_root)
    with tempfile.TemporaryDirectory() as raw:
        wkt = resources.files("grpc_tools") / "_proto"
        args = [
            "grpc_tools.protoc",
            f"-I{proto_root}",
            f"-I{wkt}",
            f"--python_out={raw}",
            f"--pyi_out={raw}",
            f"--grpc_python_out={raw}",
            PROTO_FILE,
        ]
        rc = protoc.main(args)
        if rc != 0:
            raise RuntimeError(f"protoc failed with exit code {rc}: {' '.join(args)}")
        written = []
        for rel in GENERATED_FILES:
            dest = out_root / rel
            dest.parent.mkdir(parents=True, exist_ok=True)
            if rel in _INIT_TEXT:
                text = _INIT_TEXT[rel]
            else:
                text = _rewrite(rel, (Path(raw) / rel).read_text(encoding="utf-8"))
            dest.write_text(text, encoding="utf-8")
            written.append(dest)
    return written


def diff_against(committed_root: Path, fresh_root: Path) -> list[str]:
    """Return a unified diff (one string per differing file) of two stub trees."""
    diffs = []
    for rel in GENERATED_FILES:
        a = committed_root / rel
        b = fresh_root / rel
        old = a.read_text(encoding="utf-8").splitlines(keepends=True) if a.exists() else []
        new = b.read_text(encoding="utf-8").splitlines(keepends=True)
        if old != new:
            diffs.append("".join(difflib.unified_diff(old, new, f"committed/{rel}", f"fresh/{rel}", n=1)))
    return diffs


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point; see the module docstring."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="only check that the committed stubs are fresh")
    parser.add_argument("--out", type=Path, default=STUB_ROOT, help="stub root to write (default: %(default)s)")
    args = parser.parse_args(argv)
    if args.check:
        with tempfile.TemporaryDirectory() as tmp:
            generate(Path(tmp))
            diffs = diff_against(args.out, Path(tmp))
        if diffs:
            sys.stdout.write("".join(diffs))
            print(f"stale stubs under {args.out}: run {Path(__file__).relative_to(REPO_ROOT)}", file=sys.stderr)
            return 1
        print("stubs are up to date")
        return 0
    for path in generate(args.out):
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
