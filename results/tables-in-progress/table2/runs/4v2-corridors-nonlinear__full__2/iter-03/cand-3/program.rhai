// Reward for 4 pursuers against 2 nonlinear evaders (3 obstacles); capture within 0.1 in 50 steps.
// Offline designer, generation 3, candidate 3: 3 components from 7 retrieved ones.
// Change from iter-02/cand-1 (success 99.6%, 22.86 steps): new component: a formation term, mean capture steps 22.86: capture sooner.
//
// Components (weight x the example's own scale):
// - `distance` (weight 1.0, from reward-components/distance-closing-per-pursuer): Pays each pursuer for the distance it cut this step towards the free evader that was nearest before the step: the basic dense signal for chasing and catching. Reach for it first, in 3v1 or 4v2, when pursuers wander or learning is slow; weight 1 to 20 (5 in the paper, so a full-speed step earns at most about 0.4).
// - `capture`, `finisher` (weight 1.0, from reward-components/capture-bonus-with-a-finisher-share): Defines success: 250 to the whole team per evader caught this step, plus 25 to each pursuer within the capture radius of it, so the one making the catch gets extra credit. It is the usual definition of success; size the team bonus (10 to 300) above ten times the largest per-step dense reward, or pursuers hover instead of finishing, but if it then holds most of the reward's magnitude it drowns the dense terms: shrink or drop it.
// - `spacing` (weight 1.0, from reward-components/even-spacing-at-2-pi-over-n-for-any-team): Rewards the k pursuers nearest each free evader for spreading evenly around it: (2 pi / k) over the widest gap between bearings, 1 when even, times 2, team-shared. The widest gap is where the evader breaks out, so this extends eq. 10 to 4v2 and any team size.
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

// Sparse terminal signal: the team share drives cooperation, the
// per-pursuer finisher share gives credit to whoever closes the gap.
fn c1_reward(s) {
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

fn c2_reward(s) {
  let total = 0.0;
  let groups = 0;
  for j in 0..s.n_evaders {
    if s.captured(j) { continue; }
    let angles = [];
    for i in 0..s.n_pursuers {
      let mine = true;
      for o in 0..s.n_evaders {
        if o != j && !s.captured(o) && s.distance(i, o) < s.distance(i, j) { mine = false; }
      }
      if mine { angles.push(s.angle_around(j, i)); }
    }
    let k = angles.len();
    if k < 2 { continue; }
    angles.sort();
    let widest = angles[0] + 2.0 * PI() - angles[k - 1];
    for a in 1..k { widest = max(widest, angles[a] - angles[a - 1]); }
    total += 2.0 * PI() / k / widest;
    groups += 1;
  }
  #{ spacing: if groups > 0 { 2.0 * total / groups } else { 0.0 } }
}

fn reward(s) {
    let out = #{};
    let m0 = c0_reward(s);
    out["distance"] = 1.0 * m0["distance"];
    let m1 = c1_reward(s);
    out["capture"] = 1.0 * m1["capture"];
    out["finisher"] = 1.0 * m1["finisher"];
    let m2 = c2_reward(s);
    out["spacing"] = 1.0 * m2["spacing"];
    out
}