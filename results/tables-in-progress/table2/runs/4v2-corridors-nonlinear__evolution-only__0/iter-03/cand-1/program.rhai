// Reward for 4 pursuers against 2 nonlinear evaders (3 obstacles); capture within 0.1 in 50 steps.
// Offline designer, generation 3, candidate 1: 2 components from 3 retrieved ones.
// Change from iter-01/cand-3 (success 99.6%, 22.96 steps): component adjustment: constant 0 of `basic/distance` x0.8.
//
// Components (weight x the example's own scale):
// - `distance` (weight 1.0, from basic/distance): distance to the nearest evader
// - `capture` (weight 1.0, from basic/capture): a bonus per capture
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
    #{ capture: 5.0 * s.captures_now }
}

fn reward(s) {
    let out = #{};
    let m0 = c0_reward(s);
    out["distance"] = 1.0 * m0["distance"];
    let m1 = c1_reward(s);
    out["capture"] = 1.0 * m1["capture"];
    out
}