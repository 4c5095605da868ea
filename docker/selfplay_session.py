#!/usr/bin/env python3
"""Hand an intercept session from one trainer container to another.

docker/compose.yaml runs the evader and the interceptor trainers in separate
containers that share a small volume. ``python -m uavsim.train --create-session``
prints ``session: <ticket>`` on stdout, the session's join ticket
(``<session_id>:<join_secret>``: the session id alone lets no other process
join); the two subcommands here carry that ticket across (installed in the
trainer image as ``uavsim-selfplay-session``):

``publish --file PATH -- CMD...``
    Run CMD (the evader's trainer), relay its stdout, and when it prints
    ``session: <ticket>`` write the ticket to PATH (atomically, readable by
    its owner only). SIGTERM, SIGINT and SIGHUP are forwarded to CMD; the
    exit status is CMD's. PATH is removed before CMD starts and after it
    ends.

``await --file PATH [--role interceptor]``
    Wait until PATH holds the join ticket of a session that is live on the
    server and whose ``--role`` is still free, print the ticket on stdout
    (nothing else goes to stdout) and exit 0; exit 1 when ``--timeout``
    passes first. (A session found through ``ListSessions`` comes without
    its join secret, so there is no look-up by label.)

    ticket=$(uavsim-selfplay-session await --file /run/uavsim/session-id) || exit 1
    exec python -m uavsim.train --role interceptor --session "$ticket" ...
"""

from __future__ import annotations

import argparse
import os
import re
import signal
import subprocess
import sys
import time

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
                _remove(tmp)
                fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
                with os.fdopen(fd, "w", encoding="utf-8") as f:
                    f.write(m.group(1) + "\n")
                os.replace(tmp, args.file)
                published = True
                # The log names the session, not its join secret.
                _log(f"published the join ticket of session {m.group(1).split(':', 1)[0]} to {args.file}")
        rc = child.wait()
    finally:
        if child.poll() is None:
            child.terminate()
            child.wait()
        _remove(args.file)
    return 128 - rc if rc < 0 else rc


def _candidate(client, args) -> str | None:
    from uavsim import Role, parse_join_ticket
    from uavsim.errors import NotFound

    role = Role.parse(args.role)
    try:
        with open(args.file, encoding="utf-8") as f:
            ticket = f.read().strip()
    except FileNotFoundError:
        return None
    if not ticket:
        return None
    try:
        sid, secret = parse_join_ticket(ticket)
    except ValueError:
        return None
    if secret is None:
        _log(f"{args.file} holds a bare session id, not a join ticket: the session cannot be joined with it")
        return None
    try:
        info = client.get_session(sid)
    except NotFound:
        return None  # a stale ticket from an earlier run
    if role in info.joined_roles or role not in info.spec.agent_roles:
        return None
    return ticket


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
                ticket = _candidate(client, args)
                if ticket:
                    print(ticket, flush=True)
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
    _log(f"no session with a free {args.role} role after {args.timeout:g} s (file {args.file})")
    return 1


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="uavsim-selfplay-session", description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="command", required=True)
    pub = sub.add_parser("publish", help="run the creating trainer and publish its session's join ticket")
    pub.add_argument("--file", required=True, help="where to write the join ticket")
    pub.add_argument("cmd", nargs=argparse.REMAINDER, help="-- then the command to run")
    aw = sub.add_parser("await", help="wait for a joinable session and print its join ticket")
    aw.add_argument(
        "--address", default=os.environ.get("UAVSIM_ADDRESS"), help="host:port of the server (default $UAVSIM_ADDRESS)"
    )
    aw.add_argument("--file", required=True, help="file the creating trainer's join ticket is published to")
    aw.add_argument("--role", default="interceptor", help="the role that will be joined (default interceptor)")
    aw.add_argument("--timeout", type=float, default=600.0, help="seconds to wait (default 600)")
    aw.add_argument("--poll", type=float, default=1.0, help="seconds between looks (default 1)")
    args = p.parse_args(argv)
    return publish(args) if args.command == "publish" else await_session(args)


if __name__ == "__main__":
    sys.exit(main())
