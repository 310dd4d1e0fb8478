// Reward for 4 pursuers against 2 greedy evaders (0 obstacles); capture within 0.1 in 50 steps.
// Offline designer, generation 1, candidate 3: 2 components from 2 retrieved ones.
// Change from iter-00/cand-0 (success 99.8%, 26.56 steps): weight adjustment: `basic/time` x1.5.
//
// Components (weight x the example's own scale):
// - `capture` (weight 1.0, from basic/capture): a bonus per capture
// - `time` (weight 1.5, from basic/time): a cost per step while an evader is free
fn c0_reward(s) {
    #{ capture: 10.0 * s.captures_now }
}

fn c1_reward(s) {
    #{ time: -0.1 }
}

fn reward(s) {
    let out = #{};
    let m0 = c0_reward(s);
    out["capture"] = 1.0 * m0["capture"];
    let m1 = c1_reward(s);
    out["time"] = 1.5 * m1["time"];
    out
}