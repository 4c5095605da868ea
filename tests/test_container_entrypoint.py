"""The container image, verified without a Docker engine.

No Docker engine runs where these tests run, so they check what can be
checked without one:

* ``docker/Dockerfile`` parsed statically: multi-stage, a release build of
  ``uavsim-server`` with a cached dependency layer, a bookworm builder for a
  bookworm runtime, a non-root ``USER``, ``EXPOSE 50051``, a ``HEALTHCHECK``,
  ``UAVSIM_LISTEN=0.0.0.0:50051``, every ``UAVSIM_*`` name one the server's
  ``--help`` lists, ``COPY`` sources that exist and that ``.dockerignore``
  keeps; likewise ``docker/trainer.Dockerfile``, ``docker/compose.yaml`` and
  ``deploy/k8s/`` (the YAML checks need PyYAML and skip without it).
* The server binary started the way the container starts it: the
  Dockerfile's ``ENTRYPOINT``/``CMD`` and ``ENV`` only (a clean environment,
  ``UAVSIM_LISTEN`` with a free port), from a copy outside the repository, in
  ``/`` (the image has no ``WORKDIR``), as the image's unprivileged uid
  (through ``setpriv`` when the tests run as root). It must become SERVING
  through ``grpc.health.v1.Health/Check`` (called with a raw unary call and
  the reply's one varint field decoded by hand) and exit 0 within a few
  seconds of SIGTERM.
* The ``HEALTHCHECK`` command itself against that server, once the server
  offers the ``healthcheck`` subcommand (skipped until then).
* ``docker/selfplay_session.py`` (how the compose trainers hand the session
  id across containers): ``publish`` with a stand-in trainer, ``await``
  against the same server.

The binary is ``$UAVSIM_SERVER_BIN`` or ``target/debug/uavsim-server``.
"""

from __future__ import annotations

import fnmatch
import json
import os
import re
import shlex
import shutil
import signal
import socket
import subprocess
import sys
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


@pytest.fixture(scope="module")
def dockerfile():
    assert DOCKERFILE.is_file(), "docker/Dockerfile is missing"
    return parse_dockerfile(DOCKERFILE)


@pytest.fixture(scope="module")
def runtime(dockerfile):
    return dockerfile[1][-1]


# --------------------------------------------------------------------------
# The server binary
# --------------------------------------------------------------------------


def server_bin() -> Path:
    env = os.environ.get("UAVSIM_SERVER_BIN")
    p = Path(env) if env else ROOT / "target" / "debug" / "uavsim-server"
    if not p.is_file():
        pytest.skip(f"no server binary at {p} (cargo build -p uavsim-server, or set UAVSIM_SERVER_BIN)")
    return p


@pytest.fixture(scope="module")
def server_help() -> str:
    out = subprocess.run([str(server_bin()), "--help"], capture_output=True, text=True, timeout=30)
    assert out.returncode == 0, out.stderr
    return out.stdout


def env_names_in_help(help_text: str):
    return set(re.findall(r"\[env: (\w+)=", help_text))


def has_subcommand(help_text: str, name: str) -> bool:
    m = re.search(r"^Commands:\n(.*?)(?:\n\S|\Z)", help_text, re.S | re.M)
    return bool(m) and re.search(rf"^\s+{re.escape(name)}\b", m.group(1), re.M) is not None


@pytest.fixture(scope="module")
def image_bin_dir():
    """A copy of the server binary outside the repository, in a folder the
    unprivileged user can read (standing in for /usr/local/bin)."""
    d = Path(tempfile.mkdtemp(prefix="uavsim-image-"))
    try:
        os.chmod(d, 0o755)
        shutil.copy2(server_bin(), d / "uavsim-server")
        os.chmod(d / "uavsim-server", 0o755)
        yield d
    finally:
        shutil.rmtree(d, ignore_errors=True)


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


def test_health_codec_round_trip():
    assert encode_health_request("") == b""
    assert encode_health_request("uavsim.v1.Simulator") == b"\x0a\x13uavsim.v1.Simulator"
    assert decode_health_status(b"\x08\x01") == SERVING
    assert decode_health_status(b"\x08\x02") == NOT_SERVING
    assert decode_health_status(b"") == 0


# --------------------------------------------------------------------------
# Dockerfile, statically
# --------------------------------------------------------------------------


def test_dockerfile_is_multi_stage_release_build(dockerfile):
    args, stages = dockerfile
    assert len(stages) >= 2, "docker/Dockerfile must be multi-stage (>= 2 FROM)"
    build, runtime = stages[0], stages[-1]
    assert build["name"], "the build stage needs a name for COPY --from"
    runs = [rest for kw, rest in build["instructions"] if kw == "RUN"]
    builds = [r for r in runs if "cargo build" in r]
    assert builds, "the build stage runs no cargo build"
    for r in builds:
        assert "--release" in r and "-p uavsim-server" in r, r
    # Dependency layer: a cargo build runs before the server's sources arrive.
    kinds = [(kw, rest) for kw, rest in build["instructions"]]
    first_build = next(i for i, (kw, rest) in enumerate(kinds) if kw == "RUN" and "cargo build" in rest)
    src_copy = next(i for i, (kw, rest) in enumerate(kinds) if kw == "COPY" and re.match(r"^server/?\s", rest + " "))
    assert first_build < src_copy, "no cached dependency layer: cargo build must run before COPY server"
    # Runtime: debian slim of the same release as the builder (glibc).
    assert re.match(r"^debian:[a-z]+-slim$", runtime["image"]), runtime["image"]
    release = runtime["image"].split(":")[1].removesuffix("-slim")
    assert release in build["image"], f"builder {build['image']} is not {release}: glibc would differ"
    copies = [rest for kw, rest in runtime["instructions"] if kw == "COPY" and f"--from={build['name']}" in rest]
    assert copies, "the runtime stage copies nothing from the build stage"


def test_dockerfile_runtime_user_port_env_healthcheck(runtime, server_help):
    user = last(runtime, "USER")
    assert user, "no USER in the runtime stage"
    name = user.partition(":")[0]
    assert name not in ("root", "0", ""), f"USER {user} is root"
    exposed = " ".join(rest for kw, rest in runtime["instructions"] if kw == "EXPOSE").split()
    assert "50051" in exposed or "50051/tcp" in exposed, exposed
    assert "9090" in exposed or "9090/tcp" in exposed, f"the metrics port: {exposed}"
    env = env_of(runtime)
    assert env.get("UAVSIM_LISTEN") == "0.0.0.0:50051", env
    hc = healthcheck_of(runtime)
    assert hc is not None and hc[1] is not None, "no HEALTHCHECK in the runtime stage"
    opts, argv = hc
    text = " ".join(argv)
    assert "uavsim-server" in text and "healthcheck" in text, text
    # No fixed address: the probe follows UAVSIM_LISTEN (test_dockerfile_healthcheck_command).
    assert "--address" not in text, text
    for k in ("interval", "timeout"):
        assert k in opts, f"HEALTHCHECK --{k} not set"
    entry = exec_form(last(runtime, "ENTRYPOINT") or "[]")
    assert entry and entry[0] == "/usr/local/bin/uavsim-server", entry


def test_dockerfile_env_names_exist_in_server_help(dockerfile, server_help):
    known = env_names_in_help(server_help)
    assert "UAVSIM_LISTEN" in known
    used = set(re.findall(r"\bUAVSIM_[A-Z0-9_]+\b", DOCKERFILE.read_text()))
    assert used, "the Dockerfile sets no UAVSIM_* variable"
    assert used <= known, f"not server variables: {sorted(used - known)}"


def test_dockerignore_and_copy_sources():
    pats = dockerignore_patterns()
    for required in (".git", "target", ".venv", "results", "**/__pycache__"):
        assert required in pats, f".dockerignore lacks {required}"
    assert ignored("target/debug/uavsim-server", pats)
    assert ignored("clients/python/src/uavsim/__pycache__/x.pyc", pats)
    for df in (DOCKERFILE, TRAINER_DOCKERFILE):
        _, stages = parse_dockerfile(df)
        for stage in stages:
            for src in copy_sources(stage):
                assert (ROOT / src).exists(), f"{df.name}: COPY {src}: no such path"
                assert not ignored(src.rstrip("/"), pats), f"{df.name}: COPY {src} is excluded by .dockerignore"


def test_trainer_dockerfile():
    _, stages = parse_dockerfile(TRAINER_DOCKERFILE)
    final = stages[-1]
    assert final["image"] == "python:3.11-slim", final["image"]
    user = last(final, "USER")
    assert user and user.partition(":")[0] not in ("root", "0"), user
    runs = " ".join(rest for kw, rest in final["instructions"] if kw == "RUN")
    assert "[torch]" in runs and "pip install" in runs, "the trainer image does not install clients/python[torch]"
    assert "clients/python" in " ".join(copy_sources(final))
    assert "docker/selfplay_session.py" in copy_sources(final)


# --------------------------------------------------------------------------
# Compose and Kubernetes, statically
# --------------------------------------------------------------------------


def _yaml():
    return pytest.importorskip("yaml", reason="PyYAML is not installed")


def trainer_commands(svc):
    cmd = svc.get("command")
    return " ".join(cmd) if isinstance(cmd, list) else str(cmd)


def test_compose_self_play(server_help):
    yaml = _yaml()
    doc = yaml.safe_load(COMPOSE.read_text())
    services = doc["services"]
    assert {"server", "evader", "interceptor"} <= set(services)
    base = COMPOSE.parent
    for name, svc in services.items():
        b = svc["build"]
        assert (base / b["context"] / b["dockerfile"]).is_file(), f"{name}: {b}"
    server = services["server"]
    known = env_names_in_help(server_help)
    env = server.get("environment", {})
    assert set(k for k in env if k.startswith("UAVSIM_")) <= known, sorted(set(env) - known)
    assert env.get("UAVSIM_LISTEN", "0.0.0.0:50051").endswith(":50051")
    ev, ic = trainer_commands(services["evader"]), trainer_commands(services["interceptor"])
    assert "--role evader" in ev and "--create-session" in ev
    assert "--role interceptor" in ic and "--session" in ic
    for t in ("evader", "interceptor"):
        svc = services[t]
        assert svc["depends_on"]["server"]["condition"] == "service_healthy"
        assert svc["environment"]["UAVSIM_ADDRESS"] == "server:50051"
    shared = {v.split(":")[0] for v in services["evader"]["volumes"]} & {
        v.split(":")[0] for v in services["interceptor"]["volumes"]
    }
    assert shared & set(doc.get("volumes", {})), "the trainers share no named volume"


def test_compose_train_flags_exist():
    """The flags compose passes to ``python -m uavsim.train`` are ones it has
    (skipped until clients/python/src/uavsim/train.py exists)."""
    yaml = _yaml()
    if not (ROOT / "clients/python/src/uavsim/train.py").is_file():
        pytest.skip("uavsim.train does not exist yet")
    out = subprocess.run([sys.executable, "-m", "uavsim.train", "--help"], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    services = yaml.safe_load(COMPOSE.read_text())["services"]
    for t in ("evader", "interceptor"):
        cmd = trainer_commands(services[t])
        train_part = cmd.split("uavsim.train", 1)[1]
        for flag in sorted(set(re.findall(r"(?<!\S)--[a-z][a-z0-9-]*", train_part))):
            assert flag in out.stdout, f"compose {t}: python -m uavsim.train has no {flag}"


def _bytes(quantity: str) -> int:
    """A Kubernetes memory quantity (``1536Mi``, ``2Gi``, ``512M``) in bytes."""
    units = {"Ki": 1 << 10, "Mi": 1 << 20, "Gi": 1 << 30, "K": 10**3, "M": 10**6, "G": 10**9}
    for u in sorted(units, key=len, reverse=True):
        if quantity.endswith(u):
            return int(float(quantity[: -len(u)]) * units[u])
    return int(quantity)


def test_k8s_manifests(server_help, runtime):
    yaml = _yaml()
    kust = yaml.safe_load((K8S / "kustomization.yaml").read_text())
    docs = []
    for res in kust["resources"]:
        p = K8S / res
        assert p.is_file(), res
        docs.extend(d for d in yaml.safe_load_all(p.read_text()) if d)
    assert (K8S / "README.md").is_file()
    by_kind = {}
    for d in docs:
        by_kind.setdefault(d["kind"], []).append(d)
    (dep,) = by_kind["Deployment"]
    spec = dep["spec"]
    assert spec["replicas"] >= 1
    labels = spec["template"]["metadata"]["labels"]
    assert spec["selector"]["matchLabels"].items() <= labels.items()
    (c,) = spec["template"]["spec"]["containers"]
    assert any(p["containerPort"] == 50051 for p in c["ports"])
    for probe in ("readinessProbe", "livenessProbe"):
        assert c[probe]["grpc"]["port"] == 50051, probe
    assert {"cpu", "memory"} <= set(c["resources"]["requests"]), c["resources"]
    assert {"cpu", "memory"} <= set(c["resources"]["limits"]), c["resources"]
    known = env_names_in_help(server_help)
    names = {e["name"] for e in c.get("env", [])}
    assert {n for n in names if n.startswith("UAVSIM_")} <= known, sorted(names - known)
    # A pinned version: with IfNotPresent, :latest stays whatever a node pulled first.
    assert not c["image"].endswith(":latest") and ":" in c["image"], c["image"]
    assert all(str(i.get("newTag", "")) != "latest" for i in kust.get("images", [])), kust["images"]
    # The world and reply caps fit the memory limit (0.53 KiB a world, measured
    # in the manifest's comment, plus the unread-reply budget and 256 MiB of room).
    env = {e["name"]: e.get("value") for e in c.get("env", [])}
    need = int(env["UAVSIM_MAX_TOTAL_WORLDS"]) * 0.53 * 1024 + int(env["UAVSIM_REPLY_BUDGET_TOTAL"]) + (256 << 20)
    assert need <= _bytes(c["resources"]["limits"]["memory"]), (need, c["resources"]["limits"])
    pod_sc = spec["template"]["spec"].get("securityContext", {})
    assert pod_sc.get("runAsNonRoot") is True
    ids = image_uid_gid(runtime)
    if ids:
        assert pod_sc.get("runAsUser") == ids[0]
    services = by_kind["Service"]
    headless = [s for s in services if s["spec"].get("clusterIP") == "None"]
    normal = [s for s in services if s["spec"].get("clusterIP") != "None"]
    assert headless and normal, "need a Service and a headless Service"
    for s in services:
        assert s["spec"]["selector"].items() <= labels.items(), s["metadata"]["name"]
        assert any(p["port"] == 50051 for p in s["spec"]["ports"])


# --------------------------------------------------------------------------
# The binary, started as the container starts it
# --------------------------------------------------------------------------


def test_entrypoint_serves_health_and_stops_on_sigterm(runtime, image_bin_dir):
    port = free_port()
    srv = ContainerLike(runtime, image_bin_dir, port)
    try:
        srv.wait_serving()
        # The overall status ("", what Kubernetes' grpc probe asks) and the
        # Simulator's own; an unknown service is NOT_FOUND.
        assert health_status(port, "") == SERVING
        assert health_status(port, "uavsim.v1.Simulator") == SERVING
        with pytest.raises(grpc.RpcError) as e:
            health_status(port, "no.such.Service")
        assert e.value.code() == grpc.StatusCode.NOT_FOUND
        # It listens where UAVSIM_LISTEN says (every interface, as in the image).
        deadline = time.monotonic() + 5
        while not srv.stdout_lines and time.monotonic() < deadline:
            time.sleep(0.05)
        assert srv.stdout_lines and srv.stdout_lines[0] == f"uavsim-server listening on {srv.env['UAVSIM_LISTEN']}", (
            srv.logs()
        )
        # Unprivileged, as USER makes it in the image.
        if srv.prefix:
            status = Path(f"/proc/{srv.proc.pid}/status").read_text()
            uid = int(re.search(r"^Uid:\s+(\d+)", status, re.M).group(1))
            assert uid != 0, status
            ids = image_uid_gid(runtime)
            if ids and "setpriv" in srv.prefix[0]:
                assert uid == ids[0]
        # SIGTERM (docker stop / kubelet) with a client connection still open.
        keep = grpc.insecure_channel(f"127.0.0.1:{port}", options=[("grpc.enable_http_proxy", 0)])
        try:
            grpc.channel_ready_future(keep).result(timeout=5)
            t0 = time.monotonic()
            srv.proc.send_signal(signal.SIGTERM)
            try:
                rc = srv.proc.wait(timeout=8)
            except subprocess.TimeoutExpired:
                pytest.fail(f"still running 8 s after SIGTERM\n{srv.logs()}")
            took = time.monotonic() - t0
        finally:
            keep.close()
        assert rc == 0, srv.logs()
        assert took < 6.0, f"SIGTERM to exit took {took:.1f} s"
    finally:
        srv.stop()
    if srv.unprivileged_skip:
        pytest.skip(f"served and stopped, but not as the image's user: {srv.unprivileged_skip}")


def test_dockerfile_healthcheck_command(runtime, image_bin_dir, server_help):
    """Runs the HEALTHCHECK CMD itself: exit 0 against a serving server,
    non-zero with nothing listening."""
    if not has_subcommand(server_help, "healthcheck"):
        pytest.skip("uavsim-server has no `healthcheck` subcommand yet (the image's HEALTHCHECK calls it)")
    _, cmd = healthcheck_of(runtime)
    port = free_port()
    # The server and its probe on a port other than the image's: `docker run
    # -e UAVSIM_LISTEN=0.0.0.0:PORT` moves both.
    env = {
        "PATH": f"{image_bin_dir}:/usr/bin:/bin",
        "HOME": "/nonexistent",
        **env_of(runtime),
        "UAVSIM_LISTEN": f"0.0.0.0:{port}",
    }
    down = subprocess.run(cmd, env=env, cwd="/", capture_output=True, text=True, timeout=30)
    assert down.returncode != 0, "the health check passed with no server listening"
    srv = ContainerLike(runtime, image_bin_dir, port)
    try:
        srv.wait_serving()
        up = subprocess.run(srv.prefix + cmd, env=env, cwd="/", capture_output=True, text=True, timeout=30)
        assert up.returncode == 0, f"{cmd}: rc {up.returncode}\n{up.stdout}\n{up.stderr}"
    finally:
        srv.stop()


@pytest.fixture(scope="module")
def running(runtime, image_bin_dir):
    srv = ContainerLike(runtime, image_bin_dir, free_port())
    try:
        srv.wait_serving()
        yield srv
    finally:
        srv.stop()


def test_selfplay_publish_relays_and_writes_the_id(tmp_path):
    """``publish`` relays the trainer's stdout, writes the join ticket it
    prints (for its owner's eyes only), forwards SIGTERM and returns the
    trainer's status, removing the file."""
    id_file = tmp_path / "session-id"
    id_file.write_text("stale\n")
    ticket = "s1-0123abcd:j0in5ecret"
    trainer = (
        "import signal, sys, time\n"
        "signal.signal(signal.SIGTERM, lambda *a: sys.exit(7))\n"
        "print('connecting', flush=True)\n"
        f"print('session: {ticket}', flush=True)\n"
        "time.sleep(60)\n"
    )
    proc = subprocess.Popen(
        [sys.executable, str(SELFPLAY_SESSION), "publish", "--file", str(id_file), "--", sys.executable, "-c", trainer],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline and not (id_file.exists() and id_file.read_text() == ticket + "\n"):
            time.sleep(0.05)
        assert id_file.read_text() == ticket + "\n"
        assert id_file.stat().st_mode & 0o077 == 0, oct(id_file.stat().st_mode)
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 7, err
    assert out.splitlines()[:2] == ["connecting", f"session: {ticket}"], out
    # The log names the session but keeps its join secret out.
    assert "s1-0123abcd" in err and "j0in5ecret" not in err, err
    assert not id_file.exists()


def test_selfplay_await_finds_the_evaders_session(running, tmp_path):
    """The compose interceptor's lookup: the join ticket in the shared file,
    printed once its session is live with the role free; the ticket joins
    from another client."""
    uavsim = pytest.importorskip("uavsim")
    address = f"127.0.0.1:{running.port}"

    def await_session(*args, timeout="20"):
        return subprocess.run(
            [
                sys.executable,
                str(SELFPLAY_SESSION),
                "await",
                "--address",
                address,
                "--timeout",
                timeout,
                "--poll",
                "0.1",
                *args,
            ],
            capture_output=True,
            text=True,
            timeout=60,
        )

    id_file = tmp_path / "session-id"
    id_file.write_text("s0-no-such-session:secret\n")  # a stale ticket from an earlier run
    assert await_session("--file", str(id_file), timeout="1").returncode == 1
    with uavsim.Client(address) as client:
        sess = client.create_session("intercept", num_worlds=2, seed=3, label="compose-selfplay")
        try:
            assert sess.join_ticket and sess.join_ticket.startswith(sess.session_id + ":")
            # A bare id is not offered: no other process could join with it.
            id_file.write_text(sess.session_id + "\n")
            assert await_session("--file", str(id_file), timeout="1").returncode == 1
            id_file.write_text(sess.join_ticket + "\n")
            out = await_session("--file", str(id_file))
            assert out.returncode == 0, out.stderr
            assert out.stdout.strip() == sess.join_ticket
            # What it printed is what the interceptor's trainer joins with.
            with uavsim.Client(address) as other:
                agent = other.join(out.stdout.strip(), "interceptor")
                # Once the interceptor's role is taken the session is no longer offered.
                try:
                    assert await_session("--file", str(id_file), timeout="1").returncode == 1
                finally:
                    agent.leave()
        finally:
            sess.close()
