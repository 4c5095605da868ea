"""Two Python processes play one intercept session, one role each, for 1,000
ticks, joining with the session's join ticket (the creating client hands it on)."""

import json
import subprocess
import sys
from pathlib import Path

import uavsim

WORKER = Path(__file__).with_name("_intercept_worker.py")
TICKS = 1000


def test_evader_and_interceptor_in_two_processes(client, address):
    with client.create_session("intercept", num_worlds=1, seed=21, autoreset="disabled", label="two-processes") as s:
        procs = [
            subprocess.Popen(
                [sys.executable, str(WORKER), address, s.join_ticket, role, str(TICKS)],
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
            )
            for role in ("evader", "interceptor")
        ]
        outs = []
        for p in procs:
            try:
                out, err = p.communicate(timeout=600)
            except subprocess.TimeoutExpired:
                for q in procs:
                    q.kill()
                raise
            assert p.returncode == 0, f"worker failed:\n{err[-3000:]}"
            outs.append(json.loads(out.strip().splitlines()[-1]))
        ev, ic = outs
        assert len(ev["ticks"]) == len(ic["ticks"]) == TICKS
        # both processes took part in the very same ticks
        assert ev["ticks"] == ic["ticks"]
        assert ev["episodes"] == ic["episodes"]
        assert ev["reward_sum"] != ic["reward_sum"]
        info = s.info()
        assert info.ticks >= TICKS + 1 + ev["episodes"]
        assert uavsim.Role.EVADER not in info.joined_roles  # both left
