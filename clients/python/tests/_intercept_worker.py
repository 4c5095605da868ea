"""Helper process of test_py_two_processes: joins one role of an intercept
session (by its join ticket) with the gymnasium env and steps it N ticks, then
prints a JSON summary."""

import json
import sys

import gymnasium as gym
import numpy as np

import uavsim  # noqa: F401  (registers the ids)


def main():
    address, ticket, role, ticks = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4])
    env = gym.make("uavsim/Intercept-v0", address=address, session=ticket, role=role)
    agent = env.unwrapped.agent
    rng = np.random.default_rng(0 if role == "evader" else 1)
    env.reset(seed=21)
    step_ticks, episodes, reward_sum = [], 0, 0.0
    while len(step_ticks) < ticks:
        obs, r, term, trunc, info = env.step(rng.uniform(0.45, 0.75, size=2))
        step_ticks.append(agent.last_tick)
        reward_sum += r
        if term or trunc:
            episodes += 1
            env.reset()
    env.close()
    print(json.dumps({"role": role, "ticks": step_ticks, "episodes": episodes, "reward_sum": reward_sum}))


if __name__ == "__main__":
    main()
