#!/usr/bin/env python3
"""Hand an intercept session from one trainer container to another.

docker/compose.yaml runs the evader and the interceptor trainers in separate
containers that share a small volume. ``python -m uavsim.train --create-session``
prints ``session: <id>`` on stdout; the two subcommands here carry that id
across (installed in the trainer image as ``uavsim-selfplay-session``):

``publish --file PATH -- CMD...``
    Run CMD (the evader's trainer), relay its stdout, and when it prints
    ``session: <id>`` write the id to PATH (atomically). SIGTERM, SIGINT and
    SIGHUP are forwarded to CMD; the exit status is CMD's. PATH is removed
    before CMD starts and after it ends.

``await (--file PATH | --label LABEL) [--role interceptor]``
    Wait until PATH names a session that is live on the server and whose
    ``--role`` is still free (or, with ``--label``, find the most recently
    used such session with that label through ``ListSessions``), print its id
    on stdout (nothing else goes to stdout) and exit 0; exit 1 when
    ``--timeout`` passes first.

    id=$(uavsim-selfplay-session await --file /run/uavsim/session-id) || exit 1
    exec python -m uavsim.train --role interceptor --session "$id" ...
"""

from __future__ import annotations

import argparse
import os
import re
import signal
import subprocess
import sys
import time
from typing import Optional

SESSION_LINE = re.compile(r"^session: (\S+)\s*$")


def _log(msg: str) -> None:
    print(f"uavsim-selfplay-session: {msg}", file=sys.stderr, flush=True)


def _remove(path: str) -> None:
    try:
        os.remove(path)
    except FileNotFoundError:
        pass


def publish(args) -> int:
    cmd = list(args.cmd)
    if cmd and cmd[0] == "--":
        cmd = cmd[1:]
    if not cmd:
        _log("publish: no command given")
        return 2
    _remove(args.file)
    child = subprocess.Popen(cmd, stdout=subprocess.PIPE, bufsize=0)

    def forward(signum, _frame):
        if child.poll() is None:
            child.send_signal(signum)

    for s in (signal.SIGTERM, signal.SIGINT, signal.SIGHUP):
        signal.signal(s, forward)
    published = False
    try:
        out = sys.stdout.buffer
        for raw in iter(child.stdout.readline, b""):
            out.write(raw)
            out.flush()
            m = SESSION_LINE.match(raw.decode(errors="replace"))
            if m and not published:
                tmp = f"{args.file}.tmp"
                with open(tmp, "w", encoding="utf-8") as f:
                    f.write(m.group(1) + "\n")
                os.replace(tmp, args.file)
                published = True
                _log(f"published session {m.group(1)} to {args.file}")
        rc = child.wait()
    finally:
        if child.poll() is None:
            child.terminate()
            child.wait()
        _remove(args.file)
    return 128 - rc if rc < 0 else rc


def _candidate(client, args) -> Optional[str]:
    from uavsim import Role
    from uavsim.errors import NotFound

    role = Role.parse(args.role)
    if args.file:
        try:
            with open(args.file, encoding="utf-8") as f:
                sid = f.read().strip()
        except FileNotFoundError:
            return None
        if not sid:
            return None
        try:
            info = client.get_session(sid)
        except NotFound:
            return None  # a stale id from an earlier run
        if role in info.joined_roles or role not in info.spec.agent_roles:
            return None
        return sid
    live = [
        s
        for s in client.list_sessions()
        if s.label == args.label and role in s.spec.agent_roles and role not in s.joined_roles
    ]
    if not live:
        return None
    return min(live, key=lambda s: s.idle_ms).session_id


def await_session(args) -> int:
    if not args.address:
        _log("await: no server address: pass --address or set UAVSIM_ADDRESS")
        return 2
    from uavsim import Client
    from uavsim.errors import UavsimError

    deadline = time.monotonic() + args.timeout
    client = None
    said = False
    try:
        while time.monotonic() < deadline:
            try:
                if client is None:
                    client = Client(args.address, timeout=5.0)
                sid = _candidate(client, args)
                if sid:
                    print(sid, flush=True)
                    return 0
            except UavsimError as e:  # the server is not up yet, restarting, ...
                if client is not None:
                    client.close()
                    client = None
                if not said:
                    _log(f"waiting for the server at {args.address}: {e}")
                    said = True
            time.sleep(args.poll)
    finally:
        if client is not None:
            client.close()
    where = f"file {args.file}" if args.file else f"label {args.label!r}"
    _log(f"no session with a free {args.role} role after {args.timeout:g} s ({where})")
    return 1


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="uavsim-selfplay-session", description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="command", required=True)
    pub = sub.add_parser("publish", help="run the creating trainer and publish its session id")
    pub.add_argument("--file", required=True, help="where to write the session id")
    pub.add_argument("cmd", nargs=argparse.REMAINDER, help="-- then the command to run")
    aw = sub.add_parser("await", help="wait for a session and print its id")
    aw.add_argument("--address", default=os.environ.get("UAVSIM_ADDRESS"),
                    help="host:port of the server (default $UAVSIM_ADDRESS)")
    src = aw.add_mutually_exclusive_group(required=True)
    src.add_argument("--file", help="file the creating trainer's id is published to")
    src.add_argument("--label", help="find the session by its label through ListSessions")
    aw.add_argument("--role", default="interceptor", help="the role that will be joined (default interceptor)")
    aw.add_argument("--timeout", type=float, default=600.0, help="seconds to wait (default 600)")
    aw.add_argument("--poll", type=float, default=1.0, help="seconds between looks (default 1)")
    args = p.parse_args(argv)
    return publish(args) if args.command == "publish" else await_session(args)


if __name__ == "__main__":
    sys.exit(main())
