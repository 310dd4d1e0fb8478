"""Env-steps per second of the peer simulators, on whatever cores this process
is pinned to (bench/compare.sh pins it to one).

mpe2's simple_tag (one env, PettingZoo parallel API) and JaxMARL's MPE
simple_tag (jit + vmap, with the step loop inside jax.lax.scan so Python
dispatch is not what is measured), both with random discrete actions.
Prints one JSON object per measurement.
"""

import json
import os
import sys
import time

import numpy as np


def mpe2_single(steps: int) -> float:
    from mpe2 import simple_tag_v3

    env = simple_tag_v3.parallel_env(max_cycles=25)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    agents = list(env.possible_agents)
    # Actions drawn beforehand: the simulator, not the sampler, is measured.
    table = [
        {a: int(rng.integers(env.action_space(a).n)) for a in agents} for _ in range(1000)
    ]
    done = False
    start = time.perf_counter()
    for t in range(steps):
        if done:
            env.reset()
        _, _, term, trunc, _ = env.step(table[t % len(table)])
        done = any(term.values()) or any(trunc.values()) or not env.agents
    return steps / (time.perf_counter() - start)


def jaxmarl_batched(n_envs: int, steps: int) -> float:
    import jax
    import jax.numpy as jnp
    from jaxmarl import make

    env = make("MPE_simple_tag_v3")
    agents = env.agents
    n_actions = [env.action_space(a).n for a in agents]

    def one_step(carry, _):
        key, state = carry
        key, k_act, k_step = jax.random.split(key, 3)
        acts = jax.random.split(k_act, len(agents))
        actions = {
            a: jax.random.randint(acts[i], (n_envs,), 0, n_actions[i]) for i, a in enumerate(agents)
        }
        step_keys = jax.random.split(k_step, n_envs)
        obs, state, _, _, _ = jax.vmap(env.step)(step_keys, state, actions)
        return (key, state), obs[agents[0]].sum()

    @jax.jit
    def rollout(key, state):
        (key, state), out = jax.lax.scan(one_step, (key, state), None, length=steps)
        return key, state, out

    key = jax.random.PRNGKey(0)
    _, state = jax.vmap(env.reset)(jax.random.split(key, n_envs))
    key, state, out = rollout(key, state)  # compile
    jax.block_until_ready(out)
    best = 0.0
    for _ in range(3):
        start = time.perf_counter()
        key, state, out = rollout(key, state)
        jax.block_until_ready(out)
        best = max(best, n_envs * steps / (time.perf_counter() - start))
    return best


def main() -> None:
    quick = "--quick" in sys.argv
    cores = len(os.sched_getaffinity(0))
    res = {"peer": "mpe2 simple_tag_v3", "envs": 1, "cores": cores}
    res["steps_per_s"] = mpe2_single(3000 if quick else 30000)
    print(json.dumps(res), flush=True)
    for n in [1, 64, 1024, 8192]:
        steps = max(4, (20000 if quick else 200000) // n)
        res = {"peer": "JaxMARL MPE_simple_tag_v3", "envs": n, "cores": cores}
        res["steps_per_s"] = jaxmarl_batched(n, steps)
        print(json.dumps(res), flush=True)


if __name__ == "__main__":
    main()
