// Reward for 4 pursuers against 2 nonlinear evaders (0 obstacles); capture within 0.1 in 50 steps.
// Offline designer, generation 2, candidate 1: 2 components from 7 retrieved ones.
// Change from iter-01/cand-3 (success 100.0%, 18.05 steps): component removed: the capture bonus, it holds 99% of the reward's magnitude and drowns the dense terms.
//
// Components (weight x the example's own scale):
// - `distance` (weight 1.0, from reward-components/distance-closing-per-pursuer): Pays each pursuer for the distance it cut this step towards the free evader that was nearest before the step: the basic dense signal for chasing and catching. Reach for it first, in 3v1 or 4v2, when pursuers wander or learning is slow; weight 1 to 20 (5 in the paper, so a full-speed step earns at most about 0.4).
// - `collision` (weight 1.0, from reward-components/collision-penalty-per-pursuer): Penalises a pursuer's own contacts: -0.2 for the arena wall, -0.5 for an obstacle and -0.3 for a teammate closer than 0.05. Add it in the obstacle scenario, or whenever trajectories show pursuers crashing into each other.
// Individual credit: each pursuer is paid for its own approach.
// Targets use prev_distance so they do not flip mid-step.
fn c0_reward(s) {
  let out = [];
  for i in 0..s.n_pursuers {
    let best = -1;
    let best_d = 1e9;
    for j in 0..s.n_evaders {
      let free = !s.captured(j) || s.captured_now(j);
      if free && s.prev_distance(i, j) < best_d {
        best_d = s.prev_distance(i, j);
        best = j;
      }
    }
    out.push(if best < 0 { 0.0 } else { 5.0 * s.closing(i, best) });
  }
  #{ distance: out }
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
    out["distance"] = 1.0 * m0["distance"];
    let m1 = c1_reward(s);
    out["collision"] = 1.0 * m1["collision"];
    out
}