// Reward for 4 pursuers against 2 nonlinear evaders (3 obstacles); capture within 0.1 in 50 steps.
// Offline designer, generation 3, candidate 2: 1 components from 3 retrieved ones.
// Change from iter-01/cand-3 (success 99.6%, 22.96 steps): component removed: `basic/distance`.
//
// Components (weight x the example's own scale):
// - `capture` (weight 1.0, from basic/capture): a bonus per capture
fn c0_reward(s) {
    #{ capture: 5.0 * s.captures_now }
}

fn reward(s) {
    let out = #{};
    let m0 = c0_reward(s);
    out["capture"] = 1.0 * m0["capture"];
    out
}