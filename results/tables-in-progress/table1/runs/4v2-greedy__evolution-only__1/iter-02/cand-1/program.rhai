// Reward for 4 pursuers against 2 greedy evaders (0 obstacles); capture within 0.1 in 50 steps.
// Offline designer, generation 2, candidate 1: 2 components from 2 retrieved ones.
// Change from iter-01/cand-1 (success 99.8%, 26.43 steps): new component: `a bonus per capture`.
//
// Components (weight x the example's own scale):
// - `time` (weight 1.0, from basic/time): a cost per step while an evader is free
// - `capture` (weight 1.0, from basic/capture): a bonus per capture
fn c0_reward(s) {
    #{ time: -0.1 }
}

fn c1_reward(s) {
    #{ capture: 10.0 * s.captures_now }
}

fn reward(s) {
    let out = #{};
    let m0 = c0_reward(s);
    out["time"] = 1.0 * m0["time"];
    let m1 = c1_reward(s);
    out["capture"] = 1.0 * m1["capture"];
    out
}