// Reward for 4 pursuers against 2 nonlinear evaders (3 obstacles); capture within 0.1 in 50 steps.
// Offline designer, generation 1, candidate 0: 2 components from 3 retrieved ones.
// Change from iter-00/cand-0 (success 99.6%, 23.10 steps): weight adjustment: capture bonus x0.1020 to a tenth of the magnitude, it holds 52% of the reward's magnitude and drowns the dense terms.
//
// Components (weight x the example's own scale):
// - `distance` (weight 1.0, from basic/distance): distance to the nearest evader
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
    out["distance"] = 1.0 * m0["distance"];
    let m1 = c1_reward(s);
    out["capture"] = 0.10199168174424814 * m1["capture"];
    out
}