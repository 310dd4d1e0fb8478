// Reward for 3 pursuers against 1 nonlinear evader (0 obstacles); capture within 0.1 in 50 steps.
// Offline designer, generation 3, candidate 2: 1 components from 3 retrieved ones.
// Change from iter-02/cand-1 (success 100.0%, 15.76 steps): component removed: `basic/distance`.
//
// Components (weight x the example's own scale):
// - `capture` (weight 1.0, from basic/capture): a bonus per capture
fn c0_reward(s) {
    #{ capture: 8.0 * s.captures_now }
}

fn reward(s) {
    let out = #{};
    let m0 = c0_reward(s);
    out["capture"] = 1.0 * m0["capture"];
    out
}