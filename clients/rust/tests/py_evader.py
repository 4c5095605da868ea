"""The Python evader of `rust_interceptor_vs_python_evader` (tests/examples.rs).

Usage: py_evader.py ADDR JOIN_TICKET TICKS

Joins the session of the join ticket (``<session_id>:<join_secret>``) as the evader, resets it together with the Rust
interceptor and steps TICKS ticks at roughly hover thrust, then prints
`python evader: TICKS ticks, E episodes ended`.
"""

import sys

import numpy as np

import uavsim


def main() -> None:
    addr, ticket, ticks = sys.argv[1], sys.argv[2], int(sys.argv[3])
    client = uavsim.Client(addr)
    agent = client.join(ticket, uavsim.Role.EVADER)
    n = agent.spec.num_worlds
    agent.reset()
    actions = np.full((n, 2), 0.6)
    ended = 0
    for _ in range(ticks):
        res = agent.step(actions)
        ended += int(np.count_nonzero(res.done))
    print(f"python evader: {ticks} ticks, {ended} episodes ended", flush=True)
    agent.leave()
    client.close()


if __name__ == "__main__":
    main()
