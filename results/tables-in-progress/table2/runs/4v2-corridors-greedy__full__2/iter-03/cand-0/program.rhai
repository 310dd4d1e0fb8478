// Reward for 4 pursuers against 2 greedy evaders (3 obstacles); capture within 0.1 in 50 steps.
// Offline designer, generation 3, candidate 0: 2 components from 5 retrieved ones.
// Change from iter-02/cand-2 (success 94.6%, 32.00 steps): weight adjustment: capture bonus x2, capture rate 94.6% is low.
//
// Components (weight x the example's own scale):
// - `capture`, `finisher` (weight 0.003544511883644578, from reward-components/capture-bonus-with-a-finisher-share): Defines success: 250 to the whole team per evader caught this step, plus 25 to each pursuer within the capture radius of it, so the one making the catch gets extra credit. It is the usual definition of success; size the team bonus (10 to 300) above ten times the largest per-step dense reward, or pursuers hover instead of finishing, but if it then holds most of the reward's magnitude it drowns the dense terms: shrink or drop it.
// - `idle`, `time`, `timeout` (weight 1.4, from reward-components/time-timeout-and-idling-penalties): Makes slow captures cost more: -0.1 per step for the team, -2 per evader still free when the episode ends, and -0.05 for a pursuer that moved less than a fifth of its maximum step. Use it when captures are slow, pursuers hover near the evader, or one pursuer parks while teammates work.
// Sparse terminal signal: the team share drives cooperation, the
// per-pursuer finisher share gives credit to whoever closes the gap.
fn c0_reward(s) {
  let finisher = [];
  for i in 0..s.n_pursuers {
    let hits = 0.0;
    for j in 0..s.n_evaders {
      if s.captured_now(j) && s.distance(i, j) <= s.capture_radius + 1e-6 {
        hits += 1.0;
      }
    }
    finisher.push(25.0 * hits);
  }
  #{
    capture: 250.0 * s.captures_now,
    finisher: finisher,
  }
}

// Step cost for speed, timeout cost for failure, idle cost for parking.
fn c1_reward(s) {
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
    out["capture"] = 0.003544511883644578 * m0["capture"];
    out["finisher"] = 0.003544511883644578 * m0["finisher"];
    let m1 = c1_reward(s);
    out["idle"] = 1.4 * m1["idle"];
    out["time"] = 1.4 * m1["time"];
    out["timeout"] = 1.4 * m1["timeout"];
    out
}