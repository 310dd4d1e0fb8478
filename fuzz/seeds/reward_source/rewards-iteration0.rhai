// Iteration 0: the first reward a designer writes from the knowledge base,
// in the style of the paper's Fig. 3 (iteration 0). Works for any team size.
//
// Design, before the code:
// - distance (per pursuer, weight 5): reward closing on the evader that was
//   nearest before the step, 5 * (d_before - d_after). Dense, and
//   potential-based, so it does not change which policy is optimal.
// - coordination (team, weight 0.5): penalise pursuers whose headings differ
//   a lot, a crude push towards moving as a group.
// - surround (per pursuer, weight 1): a rough encirclement hint: pay a pursuer
//   for being far round the evader from its nearest teammate.
// - capture (team, 10 per capture): the terminal bonus that defines success.

fn nearest_free_before(s, i) {
    let best = -1;
    let best_d = 1e9;
    for j in 0..s.n_evaders {
        if !s.captured(j) || s.captured_now(j) {
            let d = s.prev_distance(i, j);
            if d < best_d {
                best_d = d;
                best = j;
            }
        }
    }
    best
}

fn reward(s) {
    let n = s.n_pursuers;
    let distance = [];
    let surround = [];
    for i in 0..n {
        let j = nearest_free_before(s, i);
        if j < 0 {
            distance.push(0.0);
            surround.push(0.0);
            continue;
        }
        distance.push(5.0 * s.closing(i, j));
        // Angular gap to the nearest teammate around evader j, in [0, 1].
        let mine = s.angle_around(j, i);
        let gap = 1.0;
        for k in 0..n {
            if k != i {
                let d = abs(wrap_angle(mine - s.angle_around(j, k))) / PI();
                if d < gap { gap = d; }
            }
        }
        surround.push(if n > 1 { 1.0 * gap } else { 0.0 });
    }
    let spread = 0.0;
    let pairs = 0;
    for a in 0..n {
        for b in (a + 1)..n {
            spread += abs(wrap_angle(s.pursuer_heading(a) - s.pursuer_heading(b))) / PI();
            pairs += 1;
        }
    }
    let coordination = if pairs > 0 { -0.5 * spread / pairs } else { 0.0 };
    #{
        distance: distance,
        coordination: coordination,
        surround: surround,
        capture: 10.0 * s.captures_now,
    }
}
