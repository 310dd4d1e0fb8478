// Reward for 4 pursuers against 2 greedy evaders (0 obstacles); capture within 0.1 in 50 steps.
// Offline designer, generation 3, candidate 0: 2 components from 4 retrieved ones.
// Change from iter-02/cand-0 (success 99.8%, 26.38 steps): weight adjustment: collision penalty x2, 8.5 teammate contacts per trial.
//
// Components (weight x the example's own scale):
// - `idle`, `time`, `timeout` (weight 1.0, from reward-components/time-timeout-and-idling-penalties): Makes slow captures cost more: -0.1 per step for the team, -2 per evader still free when the episode ends, and -0.05 for a pursuer that moved less than a fifth of its maximum step. Use it when captures are slow, pursuers hover near the evader, or one pursuer parks while teammates work.
// - `collision` (weight 2.0, from reward-components/collision-penalty-per-pursuer): Penalises a pursuer's own contacts: -0.2 for the arena wall, -0.5 for an obstacle and -0.3 for a teammate closer than 0.05. Add it in the obstacle scenario, or whenever trajectories show pursuers crashing into each other.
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

// Only the pursuer at fault pays; obstacles cost most, walls least.
fn c1_reward(s) {
  let out = [];
  for i in 0..s.n_pursuers {
    let c = 0.0;
    if s.hit_wall(i) { c -= 0.2; }
    if s.hit_obstacle(i) { c -= 0.5; }
    if s.teammate_contact(i) { c -= 0.3; }
    out.push(c);
  }
  #{ collision: out }
}

fn reward(s) {
    let out = #{};
    let m0 = c0_reward(s);
    out["idle"] = 1.0 * m0["idle"];
    out["time"] = 1.0 * m0["time"];
    out["timeout"] = 1.0 * m0["timeout"];
    let m1 = c1_reward(s);
    out["collision"] = 2.0 * m1["collision"];
    out
}