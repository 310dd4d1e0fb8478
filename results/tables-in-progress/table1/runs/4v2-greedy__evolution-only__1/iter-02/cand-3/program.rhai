// Reward for 4 pursuers against 2 greedy evaders (0 obstacles); capture within 0.1 in 50 steps.
// Offline designer, generation 2, candidate 3: 1 components from 2 retrieved ones.
// Change from iter-01/cand-1 (success 99.8%, 26.43 steps): component adjustment: constant 0 of `basic/time` x2.
//
// Components (weight x the example's own scale):
// - `time` (weight 1.0, from basic/time): a cost per step while an evader is free
fn c0_reward(s) {
    #{ time: -0.2 }
}

fn reward(s) {
    let out = #{};
    let m0 = c0_reward(s);
    out["time"] = 1.0 * m0["time"];
    out
}