// The expert baseline of the paper's Table I: Apollonius partitions. Every
// free evader owns the points it reaches before any pursuer (the
// intersection of its Apollonius disks); the team is paid for keeping that
// dominance region small, and for captures.
//
// Design, before the code:
// - region (team, weight 0.5): minus the free evaders' dominance areas over
//   the arena's area. The regions are not clipped to the arena, so early in
//   an episode the ratio can exceed 1 (4 on average over sampled states):
//   the weight keeps it near the size of one step's closing reward. Dense,
//   and falls to 0 as the pursuers close the region.
// - capture (team, 10 per capture): the terminal bonus that defines success.
// Works for any team size while evaders are slower than pursuers.

fn reward(s) {
    let arena = s.arena_width * s.arena_height;
    let area = 0.0;
    for j in 0..s.n_evaders {
        area += s.apollonius_area(j);
    }
    #{
        region: -0.5 * area / arena,
        capture: 10.0 * s.captures_now,
    }
}
