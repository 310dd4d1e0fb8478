// Team reward only: a bonus per capture and a cost per step while any evader
// is free. It pays no pursuer for closing on any particular evader, so it
// does not teach the nearest-evader assignment.
fn reward(s) {
    #{
        capture: 2.0 * s.captures_now,
        time: -0.1,
    }
}
