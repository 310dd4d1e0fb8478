// Reward for 4 pursuers against 2 nonlinear evaders (3 obstacles); capture within 0.1 in 50 steps.
// Offline designer, generation 2, candidate 0: 2 components from 3 retrieved ones.
// Change from iter-01/cand-0 (success 99.7%, 23.22 steps): weight adjustment: `distance` x0.5, it dominates (90% of the magnitude).
//
// Components (weight x the example's own scale):
// - `distance` (weight 0.5, from basic/distance): distance to the nearest evader
// - `capture` (weight 0.10199168174424814, from basic/capture): a bonus per capture
fn c0_reward(s) {
    let out = [];
    for i in 0..s.n_pursuers {
        let d = 1e9;
        for j in 0..s.n_evaders {
            if !s.captured(j) { d = min(d, s.distance(i, j)); }
        }
        out.push(if d < 1e9 { -d } else { 0.0 });
    }
    #{ distance: out }
}

fn c1_reward(s) {
    #{ capture: 10.0 * s.captures_now }
}

fn reward(s) {
    let out = #{};
    let m0 = c0_reward(s);
    out["distance"] = 0.5 * m0["distance"];
    let m1 = c1_reward(s);
    out["capture"] = 0.10199168174424814 * m1["capture"];
    out
}