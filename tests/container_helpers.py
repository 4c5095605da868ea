"""Helpers of the container tests (not a test module): the Dockerfile parsed
statically, the server binary and its ``--help``, the server started as the
image's ``ENTRYPOINT`` starts it (``ContainerLike``), and
``grpc.health.v1.Health/Check`` called with a raw unary call, the request
encoded and the reply's one varint field decoded by hand.

The test modules beside it (test_dockerfile.py, test_compose_k8s.py,
test_container_runtime.py, test_selfplay_session.py) import it as a sibling
module (pytest puts ``tests/`` on ``sys.path``); their shared fixtures are in
conftest.py. Importing it skips the importing module when grpc is missing.

The binary is ``$UAVSIM_SERVER_BIN`` or ``target/debug/uavsim-server``.
"""

from __future__ import annotations

import fnmatch
import json
import os
import re
import shlex
import shutil
import socket
import subprocess
import tempfile
import threading
import time
from pathlib import Path

import pytest

grpc = pytest.importorskip("grpc")

ROOT = Path(__file__).resolve().parents[1]
DOCKERFILE = ROOT / "docker" / "Dockerfile"
TRAINER_DOCKERFILE = ROOT / "docker" / "trainer.Dockerfile"
COMPOSE = ROOT / "docker" / "compose.yaml"
K8S = ROOT / "deploy" / "k8s"
SELFPLAY_SESSION = ROOT / "docker" / "selfplay_session.py"

SERVING = 1
NOT_SERVING = 2


# --------------------------------------------------------------------------
# Dockerfile parsing
# --------------------------------------------------------------------------


def parse_dockerfile(path: Path):
    """Return ``(args, stages)``: the global ARG defaults and, per stage, a dict
    with ``image``, ``name`` and ``instructions`` (a list of (KEYWORD, text))."""
    lines = path.read_text().splitlines()
    instructions = []
    buf = ""
    for raw in lines:
        line = raw.rstrip()
        if not buf and (not line.strip() or line.lstrip().startswith("#")):
            continue
        if buf and line.lstrip().startswith("#"):
            continue  # comment lines inside a continuation are dropped
        if line.endswith("\\"):
            buf += line[:-1] + " "
            continue
        buf += line
        kw, _, rest = buf.strip().partition(" ")
        instructions.append((kw.upper(), rest.strip()))
        buf = ""
    assert not buf, f"{path}: dangling line continuation"

    args = {}
    stages = []
    for kw, rest in instructions:
        if kw == "FROM":
            words = rest.split()
            words = [w for w in words if not w.startswith("--platform")]
            image = re.sub(r"\$\{(\w+)\}|\$(\w+)", lambda m: args.get(m.group(1) or m.group(2), ""), words[0])
            name = words[2] if len(words) >= 3 and words[1].upper() == "AS" else None
            stages.append({"image": image, "name": name, "instructions": []})
        elif not stages:
            assert kw == "ARG", f"{path}: {kw} before the first FROM"
            k, _, v = rest.partition("=")
            args[k.strip()] = v.strip()
        else:
            stages[-1]["instructions"].append((kw, rest))
    return args, stages


def env_of(stage):
    """The stage's ENV as a dict (both ``K=V ...`` and legacy ``K V`` forms)."""
    env = {}
    for kw, rest in stage["instructions"]:
        if kw != "ENV":
            continue
        words = shlex.split(rest)
        if words and "=" not in words[0]:
            env[words[0]] = " ".join(words[1:])
            continue
        for w in words:
            k, _, v = w.partition("=")
            env[k] = v
    return env


def exec_form(text: str):
    text = text.strip()
    if text.startswith("["):
        return json.loads(text)
    return ["/bin/sh", "-c", text]


def last(stage, keyword):
    found = [rest for kw, rest in stage["instructions"] if kw == keyword]
    return found[-1] if found else None


def healthcheck_of(stage):
    """(options dict, argv) of the stage's HEALTHCHECK, or None."""
    text = last(stage, "HEALTHCHECK")
    if text is None:
        return None
    if text.strip().upper() == "NONE":
        return {}, None
    m = re.match(r"^(?P<opts>(?:--\S+\s+)*)CMD\s+(?P<cmd>.+)$", text.strip(), re.S)
    assert m, f"HEALTHCHECK without CMD: {text!r}"
    opts = dict(o.lstrip("-").split("=", 1) for o in m.group("opts").split())
    return opts, exec_form(m.group("cmd"))


def copy_sources(stage):
    """The build-context sources of the stage's COPY/ADD (not --from=)."""
    out = []
    for kw, rest in stage["instructions"]:
        if kw not in ("COPY", "ADD"):
            continue
        words = shlex.split(rest)
        if any(w.startswith("--from") for w in words):
            continue
        words = [w for w in words if not w.startswith("--")]
        out.extend(words[:-1])
    return out


def dockerignore_patterns():
    pats = []
    for line in (ROOT / ".dockerignore").read_text().splitlines():
        line = line.strip()
        if line and not line.startswith("#"):
            pats.append(line.rstrip("/"))
    return pats


def ignored(rel: str, patterns) -> bool:
    """Whether .dockerignore drops ``rel`` (or a folder above it); a simple
    model of Docker's rules (anchored globs, ``**``, ``!`` exceptions)."""
    parts = Path(rel).parts
    candidates = ["/".join(parts[: i + 1]) for i in range(len(parts))]
    result = False
    for pat in patterns:
        neg = pat.startswith("!")
        pat = pat[1:] if neg else pat
        globs = [pat]
        if pat.startswith("**/"):
            globs.append(pat[3:])
        for c in candidates:
            if any(fnmatch.fnmatchcase(c, g) for g in globs):
                result = not neg
                break
    return result


# --------------------------------------------------------------------------
# The server binary, started as the container starts it
# --------------------------------------------------------------------------


def server_bin() -> Path:
    env = os.environ.get("UAVSIM_SERVER_BIN")
    p = Path(env) if env else ROOT / "target" / "debug" / "uavsim-server"
    if not p.is_file():
        pytest.skip(f"no server binary at {p} (cargo build -p uavsim-server, or set UAVSIM_SERVER_BIN)")
    return p


def env_names_in_help(help_text: str):
    return set(re.findall(r"\[env: (\w+)=", help_text))


def has_subcommand(help_text: str, name: str) -> bool:
    m = re.search(r"^Commands:\n(.*?)(?:\n\S|\Z)", help_text, re.S | re.M)
    return bool(m) and re.search(rf"^\s+{re.escape(name)}\b", m.group(1), re.M) is not None


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def image_uid_gid(runtime):
    user = last(runtime, "USER")
    assert user, "the runtime stage sets no USER"
    uid, _, gid = user.partition(":")
    if not uid.isdigit():
        return None  # a name: only resolvable inside the image
    return int(uid), int(gid) if gid.isdigit() else int(uid)


def drop_privileges_prefix(runtime):
    """argv prefix that runs the command as the image's uid, or [] with the
    reason when not possible (not root, no setpriv)."""
    if os.geteuid() != 0:
        return [], f"already unprivileged (uid {os.geteuid()})"
    ids = image_uid_gid(runtime)
    setpriv = shutil.which("setpriv")
    if ids and setpriv:
        uid, gid = ids
        return [setpriv, f"--reuid={uid}", f"--regid={gid}", "--clear-groups", "--"], None
    runuser = shutil.which("runuser")
    if runuser:
        return [runuser, "-u", "nobody", "--"], None
    return [], "running as root: neither setpriv nor runuser is available"


class ContainerLike:
    """The server started as the image's ENTRYPOINT would start it."""

    def __init__(self, runtime, bin_dir: Path, port: int):
        env = env_of(runtime)
        listen = env.get("UAVSIM_LISTEN", "")
        host, _, _ = listen.rpartition(":")
        env["UAVSIM_LISTEN"] = f"{host or '0.0.0.0'}:{port}"
        env["PATH"] = f"{bin_dir}:/usr/local/bin:/usr/bin:/bin"
        env["HOME"] = "/nonexistent"
        entry = exec_form(last(runtime, "ENTRYPOINT") or "[]")
        cmd = exec_form(last(runtime, "CMD") or "[]")
        assert entry and Path(entry[0]).name == "uavsim-server", entry
        argv = [str(bin_dir / "uavsim-server")] + entry[1:] + cmd
        self.prefix, self.unprivileged_skip = drop_privileges_prefix(runtime)
        self.port = port
        self.env = env
        self.stderr = tempfile.TemporaryFile()
        self.proc = subprocess.Popen(
            self.prefix + argv,
            cwd="/",
            env=env,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=self.stderr,
            start_new_session=True,
        )
        self.stdout_lines = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self):
        for line in self.proc.stdout:
            self.stdout_lines.append(line.decode(errors="replace").rstrip("\n"))

    def logs(self) -> str:
        self.stderr.seek(0)
        return "stdout:\n" + "\n".join(self.stdout_lines) + "\nstderr:\n" + self.stderr.read().decode(errors="replace")

    def wait_serving(self, timeout=30.0):
        deadline = time.monotonic() + timeout
        last_err = None
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                pytest.fail(f"the server exited with {self.proc.returncode} before serving\n{self.logs()}")
            try:
                if health_status(self.port, "", timeout=1.0) == SERVING:
                    return
            except grpc.RpcError as e:
                last_err = e
            time.sleep(0.1)
        pytest.fail(f"not SERVING within {timeout} s (last error: {last_err})\n{self.logs()}")

    def stop(self):
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(timeout=10)
        self.stderr.close()


def encode_health_request(service: str) -> bytes:
    """HealthCheckRequest { string service = 1; } by hand."""
    data = service.encode()
    if not data:
        return b""
    n, length = len(data), b""
    while True:
        b = n & 0x7F
        n >>= 7
        length += bytes([b | (0x80 if n else 0)])
        if not n:
            break
    return b"\x0a" + length + data


def decode_health_status(msg: bytes) -> int:
    """HealthCheckResponse { ServingStatus status = 1; }: 0x08 then a varint
    (an empty message is the default, UNKNOWN = 0)."""
    if not msg:
        return 0
    assert msg[0] == 0x08, f"unexpected HealthCheckResponse bytes {msg!r}"
    value, shift = 0, 0
    for i, b in enumerate(msg[1:], start=1):
        value |= (b & 0x7F) << shift
        shift += 7
        if not b & 0x80:
            assert i == len(msg) - 1, f"trailing bytes in HealthCheckResponse {msg!r}"
            return value
    raise AssertionError(f"truncated varint in {msg!r}")


def health_status(port: int, service: str = "", timeout: float = 2.0) -> int:
    with grpc.insecure_channel(f"127.0.0.1:{port}", options=[("grpc.enable_http_proxy", 0)]) as ch:
        check = ch.unary_unary(
            "/grpc.health.v1.Health/Check",
            request_serializer=encode_health_request,
            response_deserializer=lambda b: b,
        )
        return decode_health_status(check(service, timeout=timeout))
