"""MADDPG trained in PyTorch on Corral's game, for time to quality against
`corral train --algo maddpg --base none` (bench/time_to_quality.sh).

The learner mirrors Corral's MADDPG defaults (trainer/src/learn/maddpg.rs,
learn/train.rs): one actor shared by the pursuers and a centralised critic
per pursuer, 2x64 ReLU (tanh actor output), Adam 1e-3, gamma 0.9, tau 0.01,
batch 256, replay 200k, gradient-norm clip 0.5 per network, an action
penalty of 1e-3, rewards divided by the running standard deviation of the
discounted return, Gaussian noise 0.5 -> 0.05 over the first 60% clamped to
[-1, 1], 32 games stepped together, one update round per 8 transitions after
5000. The games, the expert reward and the checkpoint trials are Corral's own
(the `corral` Python package), so only the learner differs. Every
`--checkpoint-every` transitions the shared actor is exported and played on
the checkpoint seeds; one JSON line per checkpoint goes to stdout with the
wall seconds since training started, as in Corral's checkpoints.jsonl.
"""

import argparse
import json
import time

import numpy as np
import torch
from torch import nn

import corral

CHECKPOINT_SEED = 1 << 41


def mlp(inp, out, hidden, last=None):
    layers = [nn.Linear(inp, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU(),
              nn.Linear(hidden, out)]
    if last is not None:
        layers.append(last)
    return nn.Sequential(*layers)


class ReturnScale:
    """One over the standard deviation of every pursuer's discounted return (Welford)."""

    def __init__(self, slots, gamma):
        self.ret = np.zeros(slots)
        self.gamma, self.count, self.mean, self.m2 = gamma, 0, 0.0, 0.0

    def push(self, rewards, done_rows):
        for k, r in enumerate(rewards):
            self.ret[k] = self.gamma * self.ret[k] + r
            self.count += 1
            delta = self.ret[k] - self.mean
            self.mean += delta / self.count
            self.m2 += delta * (self.ret[k] - self.mean)
            if done_rows[k]:
                self.ret[k] = 0.0

    def scale(self):
        if self.count < 2:
            return 1.0
        std = (self.m2 / (self.count - 1)) ** 0.5
        return 1.0 / std if std > 1e-6 else 1.0


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--scenario", default="3v1")
    p.add_argument("--evader", default="greedy")
    p.add_argument("--env-steps", type=int, default=300_000)
    p.add_argument("--checkpoint-every", type=int, default=25_000)
    p.add_argument("--checkpoint-trials", type=int, default=200)
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args()

    torch.set_num_threads(1)
    torch.manual_seed(a.seed)
    rng = np.random.default_rng(a.seed)
    sc = corral.Scenario(a.scenario, a.evader)
    n, d = sc.pursuers, sc.observation_len
    envs, hidden, batch, replay_cap = 32, 64, 256, 200_000
    gamma, tau, clip, reg = 0.9, 0.01, 0.5, 1e-3
    warmup, update_every = 5000, 8
    noise_start, noise_end, noise_decay = 0.5, 0.05, 0.6

    actor = mlp(d, 2, hidden, nn.Tanh())
    critics = [mlp(n * (d + 2), 1, hidden) for _ in range(n)]
    t_actor = mlp(d, 2, hidden, nn.Tanh())
    t_critics = [mlp(n * (d + 2), 1, hidden) for _ in range(n)]
    for t, s in zip([t_actor] + t_critics, [actor] + critics):
        t.load_state_dict(s.state_dict())
    a_opt = torch.optim.Adam(actor.parameters(), lr=1e-3)
    c_opt = [torch.optim.Adam(c.parameters(), lr=1e-3) for c in critics]

    obs_buf = np.zeros((replay_cap, n, d), np.float32)
    act_buf = np.zeros((replay_cap, n, 2), np.float32)
    rew_buf = np.zeros((replay_cap, n), np.float32)
    nxt_buf = np.zeros((replay_cap, n, d), np.float32)
    term_buf = np.zeros(replay_cap, np.float32)
    stored = 0

    # Training games start from seeds of their own (far from the trials').
    next_seed = a.seed * 1_000_000_007
    games = []
    for _ in range(envs):
        g = corral.Game(sc, seed=next_seed)
        next_seed += 1
        games.append(g)
    scale = ReturnScale(envs * n, gamma)

    def soft(target, net):
        with torch.no_grad():
            for tp, sp in zip(target.parameters(), net.parameters()):
                tp.mul_(1 - tau).add_(tau * sp)

    def update():
        idx = torch.from_numpy(rng.integers(0, min(stored, replay_cap), batch))
        o, ac = torch.from_numpy(obs_buf[idx]), torch.from_numpy(act_buf[idx])
        r, o2 = torch.from_numpy(rew_buf[idx]), torch.from_numpy(nxt_buf[idx])
        term = torch.from_numpy(term_buf[idx])
        k = scale.scale()
        with torch.no_grad():
            a2 = t_actor(o2)
        x = torch.cat([o.reshape(batch, -1), ac.reshape(batch, -1)], 1)
        x2 = torch.cat([o2.reshape(batch, -1), a2.reshape(batch, -1)], 1)
        for i in range(n):
            with torch.no_grad():
                y = k * r[:, i] + gamma * (1 - term) * t_critics[i](x2).squeeze(1)
            loss = ((critics[i](x).squeeze(1) - y) ** 2).mean()
            c_opt[i].zero_grad()
            loss.backward()
            nn.utils.clip_grad_norm_(critics[i].parameters(), clip)
            c_opt[i].step()
            soft(t_critics[i], critics[i])
        new = actor(o)
        loss = 0.0
        for i in range(n):
            joint = torch.cat([ac[:, :i], new[:, i:i + 1], ac[:, i + 1:]], 1)
            xi = torch.cat([o.reshape(batch, -1), joint.reshape(batch, -1)], 1)
            loss = loss - critics[i](xi).mean() + reg * (new[:, i] ** 2).mean()
        a_opt.zero_grad()
        loss.backward()
        nn.utils.clip_grad_norm_(actor.parameters(), clip)
        a_opt.step()
        soft(t_actor, actor)

    def checkpoint():
        layers = []
        linears = [m for m in actor if isinstance(m, nn.Linear)]
        for j, lin in enumerate(linears):
            w = lin.weight.detach().numpy().T.astype(np.float32).copy()
            b = lin.bias.detach().numpy().astype(np.float32).copy()
            layers.append((w, b, "tanh" if j == len(linears) - 1 else "relu"))
        act = corral.Actor(corral.export_actor(layers, sc))
        e = corral.evaluate(act, sc, a.checkpoint_trials, CHECKPOINT_SEED, threads=1)
        sr = e["success_rate"]
        steps = e["mean_capture_steps"] if e["successes"] else 0.0
        return sr, sr * steps + (1 - sr) * sc.step_limit

    start = time.perf_counter()
    steps, due, next_cp = 0, 0, a.checkpoint_every
    obs = np.stack([g.observe() for g in games])
    while steps < a.env_steps:
        frac = min(steps / max(noise_decay * a.env_steps, 1.0), 1.0)
        noise = noise_start + (noise_end - noise_start) * frac
        with torch.no_grad():
            out = actor(torch.from_numpy(obs)).numpy()
        acts = np.clip(out + noise * rng.standard_normal(out.shape, dtype=np.float32), -1, 1)
        rewards = np.zeros((envs, n), np.float32)
        done = np.zeros(envs, bool)
        for k, g in enumerate(games):
            s = g.step(acts[k])
            rewards[k] = s["rewards"]
            done[k] = s["done"]
            slot = stored % replay_cap
            obs_buf[slot], act_buf[slot], rew_buf[slot] = obs[k], acts[k], s["rewards"]
            nxt_buf[slot] = g.observe()
            # Capture ends the return; the step limit only truncates it.
            term_buf[slot] = float(s["success"])
            stored += 1
            if s["done"]:
                g.reset(next_seed)
                next_seed += 1
            obs[k] = g.observe()
        scale.push(rewards.reshape(-1), np.repeat(done, n))
        steps += envs
        if stored >= max(warmup, batch):
            due += envs
            while due >= update_every:
                due -= update_every
                update()
        if steps >= next_cp or steps >= a.env_steps:
            next_cp += a.checkpoint_every
            sr, steps_all = checkpoint()
            print(json.dumps({"env_steps": steps, "success_rate": sr, "steps_all": steps_all,
                              "seconds": time.perf_counter() - start}), flush=True)


if __name__ == "__main__":
    main()
