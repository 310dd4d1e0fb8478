// Reward for 4 pursuers against 2 greedy evaders (0 obstacles); capture within 0.1 in 50 steps.
// Offline designer, generation 1, candidate 0: 2 components from 2 retrieved ones.
// Change from iter-00/cand-0 (success 99.8%, 26.56 steps): weight adjustment: capture bonus x0.0152 to a tenth of the magnitude, it holds 88% of the reward's magnitude and drowns the dense terms.
//
// Components (weight x the example's own scale):
// - `capture` (weight 0.015203556719952565, from basic/capture): a bonus per capture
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
    out["capture"] = 0.015203556719952565 * m0["capture"];
    let m1 = c1_reward(s);
    out["time"] = 1.0 * m1["time"];
    out
}