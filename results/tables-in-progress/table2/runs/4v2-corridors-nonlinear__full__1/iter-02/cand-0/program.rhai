// Reward for 4 pursuers against 2 nonlinear evaders (3 obstacles); capture within 0.1 in 50 steps.
// Offline designer, generation 2, candidate 0: 2 components from 7 retrieved ones.
// Change from iter-01/cand-3 (success 99.8%, 22.82 steps): new component: `Balanced pair assignment for 4v2` in place of the closing term, 2 evaders and closing on the nearest sends every pursuer after the same one.
//
// Components (weight x the example's own scale):
// - `capture`, `finisher` (weight 0.001350828304828636, from reward-components/capture-bonus-with-a-finisher-share): Defines success: 250 to the whole team per evader caught this step, plus 25 to each pursuer within the capture radius of it, so the one making the catch gets extra credit. It is the usual definition of success; size the team bonus (10 to 300) above ten times the largest per-step dense reward, or pursuers hover instead of finishing, but if it then holds most of the reward's magnitude it drowns the dense terms: shrink or drop it.
// - `assigned` (weight 1.0, from reward-components/balanced-pair-assignment-for-4v2): Splits a 4v2 team into two pairs, one per evader, so all four do not chase the same target. While two are free, the cheapest halving by prior distance sets targets, paying 5 * closing on one's own; then all chase the survivor.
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

fn c1_reward(s) {
  let n = s.n_pursuers;
  let free = [];
  for j in 0..s.n_evaders {
    if !s.captured(j) || s.captured_now(j) { free.push(j); }
  }
  if free.len() == 0 { return #{ assigned: 0.0 }; }
  let pick = -1;
  if free.len() == 2 {
    let best = 1e9;
    for mask in 0..(1 << n) {
      let cost = 0.0;
      let count = 0;
      for i in 0..n {
        let bit = (mask >> i) & 1;
        count += bit;
        cost += s.prev_distance(i, free[1 - bit]);
      }
      if count == n / 2 && cost < best { best = cost; pick = mask; }
    }
  }
  let out = [];
  for i in 0..n {
    let j = if pick < 0 { free[0] } else { free[1 - ((pick >> i) & 1)] };
    out.push(5.0 * s.closing(i, j));
  }
  #{ assigned: out }
}

fn reward(s) {
    let out = #{};
    let m0 = c0_reward(s);
    out["capture"] = 0.001350828304828636 * m0["capture"];
    out["finisher"] = 0.001350828304828636 * m0["finisher"];
    let m1 = c1_reward(s);
    out["assigned"] = 1.0 * m1["assigned"];
    out
}