// Reward for 4 pursuers against 2 nonlinear evaders (3 obstacles); capture within 0.1 in 50 steps.
// Offline designer, generation 3, candidate 1: 1 components from 7 retrieved ones.
// Change from iter-02/cand-1 (success 99.6%, 22.86 steps): component removed: the capture bonus, it holds 99% of the reward's magnitude and drowns the dense terms.
//
// Components (weight x the example's own scale):
// - `distance` (weight 1.0, from reward-components/distance-closing-per-pursuer): Pays each pursuer for the distance it cut this step towards the free evader that was nearest before the step: the basic dense signal for chasing and catching. Reach for it first, in 3v1 or 4v2, when pursuers wander or learning is slow; weight 1 to 20 (5 in the paper, so a full-speed step earns at most about 0.4).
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
    out.push(if best < 0 { 0.0 } else { 10.0 * s.closing(i, best) });
  }
  #{ distance: out }
}

fn reward(s) {
    let out = #{};
    let m0 = c0_reward(s);
    out["distance"] = 1.0 * m0["distance"];
    out
}