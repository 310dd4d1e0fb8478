"""One MADDPG update round in PyTorch, the same shapes as Corral's
`trainer/benches/update.rs`: 3 agents, observation 12 each, actors and
centralised critics 2x64 ReLU, Adam, target networks with soft updates,
gradient clipping 0.5. Prints one JSON line per batch size with the median
seconds per round. Run it pinned to one core (bench/compare_update.sh does).
"""

import json
import statistics
import sys
import time

import torch
from torch import nn

torch.set_num_threads(1)
N, OBS, ACT, H = 3, 12, 2, 64


def mlp(inp, out, last=None):
    layers = [nn.Linear(inp, H), nn.ReLU(), nn.Linear(H, H), nn.ReLU(), nn.Linear(H, out)]
    if last:
        layers.append(last)
    return nn.Sequential(*layers)


def main():
    quick = "--quick" in sys.argv
    torch.manual_seed(0)
    actors = [mlp(OBS, ACT, nn.Tanh()) for _ in range(N)]
    critics = [mlp(N * (OBS + ACT), 1) for _ in range(N)]
    t_actors = [mlp(OBS, ACT, nn.Tanh()) for _ in range(N)]
    t_critics = [mlp(N * (OBS + ACT), 1) for _ in range(N)]
    for t, s in zip(t_actors + t_critics, actors + critics):
        t.load_state_dict(s.state_dict())
    a_opt = [torch.optim.Adam(a.parameters(), lr=1e-3) for a in actors]
    c_opt = [torch.optim.Adam(c.parameters(), lr=1e-3) for c in critics]
    replay = 100_000
    obs = torch.randn(replay, N, OBS)
    act = torch.rand(replay, N, ACT) * 2 - 1
    rew = torch.randn(replay, N)
    nxt = torch.randn(replay, N, OBS)
    term = (torch.rand(replay) < 0.05).float()

    def round_(batch):
        idx = torch.randint(0, replay, (batch,))
        o, a, r, o2, d = obs[idx], act[idx], rew[idx], nxt[idx], term[idx]
        with torch.no_grad():
            a2 = torch.stack([t_actors[j](o2[:, j]) for j in range(N)], 1)
        x = torch.cat([o.reshape(batch, -1), a.reshape(batch, -1)], 1)
        x2 = torch.cat([o2.reshape(batch, -1), a2.reshape(batch, -1)], 1)
        for i in range(N):
            with torch.no_grad():
                y = r[:, i] + 0.95 * (1 - d) * t_critics[i](x2).squeeze(1)
            loss = ((critics[i](x).squeeze(1) - y) ** 2).mean()
            c_opt[i].zero_grad()
            loss.backward()
            nn.utils.clip_grad_norm_(critics[i].parameters(), 0.5)
            c_opt[i].step()
            new = a.clone()
            new[:, i] = actors[i](o[:, i])
            xa = torch.cat([o.reshape(batch, -1), new.reshape(batch, -1)], 1)
            p_loss = -critics[i](xa).mean()
            a_opt[i].zero_grad()
            p_loss.backward()
            nn.utils.clip_grad_norm_(actors[i].parameters(), 0.5)
            a_opt[i].step()
        with torch.no_grad():
            for t, s in zip(t_actors + t_critics, actors + critics):
                for tp, sp in zip(t.parameters(), s.parameters()):
                    tp.mul_(0.99).add_(sp, alpha=0.01)

    for batch in (1024, 256):
        for _ in range(20):
            round_(batch)
        times = []
        for _ in range(50 if quick else 300):
            start = time.perf_counter()
            round_(batch)
            times.append(time.perf_counter() - start)
        print(json.dumps({
            "peer": f"PyTorch {torch.__version__}", "batch": batch,
            "median_s": statistics.median(times), "rounds_per_s": 1 / statistics.median(times),
        }), flush=True)


if __name__ == "__main__":
    main()
