// Reward for 4 pursuers against 2 nonlinear evaders (3 obstacles); capture within 0.1 in 50 steps.
// Offline designer, generation 3, candidate 1: 2 components from 3 retrieved ones.
// Change from iter-02/cand-1 (success 99.8%, 23.19 steps): component removed: `basic/distance`.
//
// Components (weight x the example's own scale):
// - `capture` (weight 0.10199168174424814, from basic/capture): a bonus per capture
// - `time` (weight 1.0, from basic/time): a cost per step while an evader is free
fn c0_reward(s) {
    #{ capture: 10.0 * s.captures_now }
}

fn c1_reward(s) {
    #{ time: -0.1 }
}

fn reward(s) {
    let out = #{};
    let m0 = c0_reward(s);
    out["capture"] = 0.10199168174424814 * m0["capture"];
    let m1 = c1_reward(s);
    out["time"] = 1.0 * m1["time"];
    out
}