// Reward for 4 pursuers against 2 greedy evaders (3 obstacles); capture within 0.1 in 50 steps.
// Offline designer, generation 1, candidate 1: 1 components from 5 retrieved ones.
// Change from iter-00/cand-0 (success 93.6%, 32.16 steps): component removed: the capture bonus, it holds 99% of the reward's magnitude and drowns the dense terms.
//
// Components (weight x the example's own scale):
// - `idle`, `time`, `timeout` (weight 1.0, from reward-components/time-timeout-and-idling-penalties): Makes slow captures cost more: -0.1 per step for the team, -2 per evader still free when the episode ends, and -0.05 for a pursuer that moved less than a fifth of its maximum step. Use it when captures are slow, pursuers hover near the evader, or one pursuer parks while teammates work.
// Step cost for speed, timeout cost for failure, idle cost for parking.
fn c0_reward(s) {
  let idle = [];
  let step_max = s.pursuer_speed * s.dt;
  for i in 0..s.n_pursuers {
    let moved = length(s.pursuer(i) - s.prev_pursuer(i));
    idle.push(if moved < 0.2 * step_max { -0.05 } else { 0.0 });
  }
  let left = 0;
  for j in 0..s.n_evaders {
    if !s.captured(j) { left += 1; }
  }
  #{
    time: -0.1,
    timeout: if s.done && left > 0 { -2.0 * left } else { 0.0 },
    idle: idle,
  }
}

fn reward(s) {
    let out = #{};
    let m0 = c0_reward(s);
    out["idle"] = 1.0 * m0["idle"];
    out["time"] = 1.0 * m0["time"];
    out["timeout"] = 1.0 * m0["timeout"];
    out
}