// The converged 3v1 reward, after the paper's Fig. 3 (final iteration) and
// eq. 10. Written for one evader; with more it looks at evader 0.
//
// Design, before the code:
// - distance (per pursuer, weight 5): closing on the evader, as at iteration 0.
// - surround (team): r_s = 20 * exp(lambda), with
//   lambda = -2 * sum over pursuer pairs i < j of
//            | cos|theta_i - theta_j| - cos(2 pi / 3) |,
//   theta_i the angle of pursuer i around the evader after the step. It is 20
//   when the three pursuers stand 120 degrees apart, the geometry that leaves
//   the evader no gap to run through, and decays smoothly away from it.
// - capture (team, 250 per capture): the terminal bonus. It must beat
//   hovering: a capture ends the episode, and a perfect formation held
//   forever is worth up to 20 / (1 - gamma) = 200 at gamma 0.9. With 10,
//   pursuers learn to circle the evader and capture in under 20% of trials;
//   with 250 they capture in over 90%.
// - time (team, -0.1 per step): finish sooner.

fn reward(s) {
    let target = -0.5; // cos(2 pi / 3)
    let lambda = 0.0;
    // |theta_i - theta_j| for every pair i < j.
    for gap in s.pair_gaps(0) {
        lambda += abs(cos(gap) - target);
    }
    #{
        distance: 5.0 * s.closings(0),
        surround: 20.0 * exp(-2.0 * lambda),
        capture: 250.0 * s.captures_now,
        time: -0.1,
    }
}
