// Reward for 4 pursuers against 2 greedy evaders (3 obstacles); capture within 0.1 in 50 steps.
// Offline designer, generation 0, candidate 0: 2 components from 2 retrieved ones.
// Design: the team's capture and time terms (the actors choose their targets, so no term pays a pursuer for closing on one).
//
// Components (weight x the example's own scale):
// - `capture` (weight 1.0, from basic/capture): a bonus per capture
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
    out["capture"] = 1.0 * m0["capture"];
    let m1 = c1_reward(s);
    out["time"] = 1.0 * m1["time"];
    out
}