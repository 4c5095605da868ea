"""``docker/Dockerfile`` and ``docker/trainer.Dockerfile``, parsed statically
(no Docker engine runs where these tests run): multi-stage, a release build of
``uavsim-server`` with a cached dependency layer, a bookworm builder for a
bookworm runtime, a non-root ``USER``, ``EXPOSE 50051``, a ``HEALTHCHECK``,
``UAVSIM_LISTEN=0.0.0.0:50051``, every ``UAVSIM_*`` name one the server's
``--help`` lists, ``COPY`` sources that exist and that ``.dockerignore`` keeps;
the trainer image installs ``clients/python[torch]`` as a non-root user.
"""

from __future__ import annotations

import re

from container_helpers import (
    DOCKERFILE,
    ROOT,
    TRAINER_DOCKERFILE,
    copy_sources,
    dockerignore_patterns,
    env_names_in_help,
    env_of,
    exec_form,
    healthcheck_of,
    ignored,
    last,
    parse_dockerfile,
)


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
