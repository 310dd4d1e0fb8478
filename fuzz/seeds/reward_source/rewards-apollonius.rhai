// The "Apollonius partitions" expert reward of the MADDPG and QMIX baselines
// (the paper's Section IV-B): the pursuers are paid for shrinking the free
// evaders' Apollonius dominance regions, the points an evader reaches before
// every pursuer. Any team size.
//
// Design, before the code:
// - area (team, weight 0.5): minus the summed dominance area of the free
//   evaders after the step (0 once captured). The state API gives the area
//   now, not one step before, so this is a level penalty rather than a
//   difference: summed over an episode it pays for shrinking the regions
//   early and for capturing, which empties them.
// - capture (team, 10 per capture): the terminal bonus; it ends the episode
//   and with it the area penalty, so it must outweigh a few steps of area.
// - time (team, -0.1 per step): finish sooner even when the area is small.

fn reward(s) {
    let area = 0.0;
    for j in 0..s.n_evaders {
        area += s.apollonius_area(j);
    }
    #{
        area: -0.5 * area,
        capture: 10.0 * s.captures_now,
        time: -0.1,
    }
}
