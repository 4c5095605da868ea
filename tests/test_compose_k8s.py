"""``docker/compose.yaml`` (self-play: a server and two trainers, the evader
creating the session, the interceptor joining it) and ``deploy/k8s/`` (a
Deployment with gRPC probes, resources, a pinned image, caps that fit the
memory limit, a non-root pod, a Service and a headless Service), parsed
statically; the ``UAVSIM_*`` names they set are ones the server's ``--help``
lists and the trainer flags ones ``python -m uavsim.train`` has. The YAML
checks need PyYAML and skip without it.
"""

from __future__ import annotations

import re
import subprocess
import sys

import pytest
from container_helpers import COMPOSE, K8S, ROOT, env_names_in_help, image_uid_gid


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
