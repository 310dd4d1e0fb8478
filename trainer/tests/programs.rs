//! Reward programs: the shipped examples pass the contract, the paper's final
//! reward matches the same formula in Rust, and every hostile program ends in
//! bounded time with a clear error while training keeps what it recorded.

use corral_core::{EvaderKind, Evaders, Rng, Scenario, ScenarioParams, State, Vec2};
use corral_trainer::learn::train::train;
use corral_trainer::reward::RewardInput;
use corral_trainer::reward::program::{
    CheckedProgram, Limits, Program, ProgramState, sample_states,
};
use std::time::{Duration, Instant};

mod common;
use common::{Collect, small_config};

fn example(name: &str) -> String {
    std::fs::read_to_string(format!(
        "{}/../knowledge/rewards/{name}",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap()
}

fn scenario(n: usize, m: usize) -> Scenario {
    Scenario::new(&ScenarioParams::new(n, m, EvaderKind::Greedy), &[]).unwrap()
}

#[test]
fn the_examples_pass_the_contract() {
    let cases = [
        ("iteration0.rhai", 3, 1),
        ("iteration0.rhai", 4, 2),
        ("final_3v1.rhai", 3, 1),
    ];
    for (name, n, m) in cases {
        let states = sample_states(&scenario(n, m), 6, 1).unwrap();
        let checked = CheckedProgram::check(&example(name), Limits::default(), &states)
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        let stats = checked.components();
        assert!(
            stats.iter().any(|c| c.name == "capture"),
            "{name}: {stats:?}"
        );
        for c in stats {
            assert!(
                c.min <= c.mean + 1e-9 && c.mean <= c.max + 1e-9,
                "{name} {}",
                c.name
            );
        }
    }
}

/// Eq. 10's surround term written directly in Rust.
fn surround(state: &State) -> f64 {
    let e = state.evaders()[0];
    let theta: Vec<f64> = state
        .pursuers()
        .iter()
        .map(|p| (f64::from(p.y) - f64::from(e.y)).atan2(f64::from(p.x) - f64::from(e.x)))
        .collect();
    let target = (2.0 * std::f64::consts::PI / 3.0).cos();
    let mut lambda = 0.0;
    for i in 0..theta.len() {
        for j in i + 1..theta.len() {
            lambda += ((theta[i] - theta[j]).abs().cos() - target).abs();
        }
    }
    20.0 * (-2.0 * lambda).exp()
}

#[test]
fn the_final_reward_matches_its_formula_in_rust() {
    let sc = scenario(3, 1);
    let program = Program::compile(&example("final_3v1.rhai"), Limits::default()).unwrap();
    let mut rng = Rng::new(8);
    let mut compared = 0;
    for seed in 0..40 {
        let mut ev = Evaders::for_scenario(&sc);
        let mut state = State::reset(&sc, &mut ev, seed).unwrap();
        while !state.done() {
            let actions: Vec<Vec2> = (0..3).map(|_| rng.unit_vector()).collect();
            let info = corral_core::step(&sc, &mut state, &mut ev, &actions).unwrap();
            let input = RewardInput {
                scenario: &sc,
                state: &state,
                info: &info,
                actions: &actions,
            };
            let c = program.call(&ProgramState::of(&input)).unwrap();
            let k = c.names.iter().position(|n| n == "surround").unwrap();
            let got = c.values[k * 3];
            assert!(
                (got - surround(&state)).abs() < 1e-9,
                "{got} vs {}",
                surround(&state)
            );
            let d = c.names.iter().position(|n| n == "distance").unwrap();
            for i in 0..3 {
                let d64 = |a: Vec2, b: Vec2| {
                    (f64::from(a.x) - f64::from(b.x)).hypot(f64::from(a.y) - f64::from(b.y))
                };
                let before = d64(state.prev_pursuers()[i], state.prev_evaders()[0]);
                let after = d64(state.pursuers()[i], state.evaders()[0]);
                assert!((c.values[d * 3 + i] - 5.0 * (before - after)).abs() < 1e-9);
            }
            compared += 1;
        }
    }
    assert!(compared > 1000, "{compared} states");
}

/// Compiles and runs `src` on a few sampled 3v1 states; returns the error text.
fn failure(src: &str, limits: Limits) -> String {
    let start = Instant::now();
    let states = sample_states(&scenario(3, 1), 2, 0).unwrap();
    let result = CheckedProgram::check(src, limits, &states).map(|_| ());
    // The limits are counted in operations and the thread's CPU time; this
    // bound only says the program was stopped at all, however loaded the
    // machine (a program let run would not end).
    assert!(
        start.elapsed() < Duration::from_secs(30),
        "took {:?}",
        start.elapsed()
    );
    result.expect_err("a hostile program passed").to_string()
}

#[test]
fn hostile_programs_end_in_bounded_time_with_clear_errors() {
    let d = Limits::default();
    let cases: [(&str, &str); 18] = [
        ("fn reward(s) { loop { } }", "too many operations"),
        (
            "fn f(x) { f(x + 1) }\nfn reward(s) { f(0) }",
            "nested calls too deeply",
        ),
        (
            "fn reward(s) {\n let a = [];\n a.pad(100000, 0);\n #{x: 1.0} }",
            "array",
        ),
        (
            "fn reward(s) {\n let t = \"xy\";\n for i in 0..64 { t += t; }\n #{x: 1.0} }",
            "string",
        ),
        ("fn reward(s) { #{x: s.pursuer(\"a\").x} }", "pursuer"),
        ("fn reward(s) { #{x: \"fast\"} }", "is a string"),
        ("fn reward(s) { 1.0 }", "must return a map"),
        ("fn reward(s) { #{} }", "empty map"),
        ("fn reward(s) { #{x: [1.0, 2.0]} }", "one per pursuer (3)"),
        (
            "fn reward(s) { #{x: [1.0, \"a\", 2.0]} }",
            "`x`[1] is a string",
        ),
        ("fn reward(s) { #{x: 0.0 / 0.0} }", "not a finite number"),
        ("fn reward(s) { #{x: 1 / 0} }", "Division by zero"),
        ("fn reward(s) { #{x: s.speed} }", "speed"),
        ("fn reward(s) { #{x: s.pursuer(7).x} }", "out of range"),
        ("fn reward(s) { #{x: 1e300} }", "beyond the limit"),
        (
            "fn reward(s) { if s.step > 3 { #{a: 1.0} } else { #{b: 1.0} } }",
            "same names",
        ),
        ("fn helper(s) { 1 }", "must define `fn reward(s)`"),
        (
            "fn reward(s) { #{x: 2.0 * [1.0, \"a\", 3.0]} }",
            "only arrays of numbers",
        ),
    ];
    for (src, want) in cases {
        let err = failure(src, d);
        assert!(err.contains(want), "{src:?}: {err}");
    }
    // Errors inside the program say where.
    let err = failure("fn reward(s) {\n  let x = 1;\n  #{x: s.pursuer(9).x}\n}", d);
    assert!(err.starts_with("line 3, column"), "{err}");
    let err = failure("fn reward(s) {\n  let x = ;\n}", d);
    assert!(err.starts_with("line 2, column"), "{err}");
    // No eval and no modules.
    assert!(failure("fn reward(s) { eval(\"1\") }", d).contains("eval"));
    assert!(failure("import \"fs\" as fs;\nfn reward(s) { #{x: 1.0} }", d).starts_with("line 1"));
    // Time: a tight limit stops a long but finite loop.
    let slow = Limits {
        cpu_time: Duration::from_micros(1),
        operations: u64::MAX,
        ..d
    };
    let err = failure(
        "fn reward(s) { let t = 0; for i in 0..10000000 { t += i; } #{x: 1.0} }",
        slow,
    );
    assert!(err.contains("ran out of time"), "{err}");
}

#[test]
fn a_program_over_the_cost_budget_fails_its_check() {
    // Within every per-call limit, and 86 s instead of 6 s of training when
    // it was allowed (issue 23): a 9,000-iteration loop at each call.
    let slow = "fn reward(s) { let t = 0.0; for k in 0..9000 { t += k; } #{ d: s.closings(0) } }";
    let states = sample_states(&scenario(3, 1), 2, 0).unwrap();
    let err = CheckedProgram::check(slow, Limits::default(), &states)
        .err()
        .expect("the slow program passes")
        .to_string();
    assert!(err.contains("`reward` is too slow"), "{err}");
    assert!(
        err.contains("over the budget of 3000 (1000 per pursuer)"),
        "{err}"
    );
    // The budget stops it, not a per-call limit; and it is counted, so the
    // verdict is the same on every machine and at every load.
    let unbounded = Limits {
        operations_per_pursuer: u64::MAX,
        ..Limits::default()
    };
    let cost = CheckedProgram::check(slow, unbounded, &states)
        .unwrap()
        .cost();
    assert!(cost.operations > 10_000.0, "{cost:?}");
    let again = CheckedProgram::check(slow, unbounded, &states)
        .unwrap()
        .cost();
    assert_eq!(again.operations, cost.operations);
    // The shipped programs cost a small part of it, in teams up to 4v2.
    for (name, n, m) in [("iteration0.rhai", 4, 2), ("final_3v1.rhai", 3, 1)] {
        let states = sample_states(&scenario(n, m), 2, 0).unwrap();
        let cost = CheckedProgram::check(&example(name), Limits::default(), &states)
            .unwrap()
            .cost();
        assert!(cost.operations < 300.0 * n as f64, "{name}: {cost:?}");
    }
}

#[test]
fn training_survives_a_program_that_fails_midway() {
    // Fast pursuers, a static evader and a wide capture radius: some episodes
    // end in capture before any reaches step 45, where the program breaks.
    let p = ScenarioParams {
        pursuer_speed: 2.0,
        evader_speed: 0.0,
        capture_radius: 0.3,
        min_start_distance: 0.3,
        ..ScenarioParams::new(3, 1, EvaderKind::Greedy)
    };
    let sc = Scenario::new(&p, &[]).unwrap();
    let src = "fn reward(s) { if s.step == 45 { loop { } } #{d: 5.0 * (dist(s.prev_pursuer(0), s.prev_evader(0)) - dist(s.pursuer(0), s.evader(0))), c: 10.0 * s.captures_now} }";
    let mut reward = CheckedProgram::for_scenario(src, &sc, Limits::default())
        .unwrap()
        .reward();
    let mut rec = Collect::default();
    let err =
        train(&sc, &mut reward, &small_config(1, 8_000), &mut rec).expect_err("the program fails");
    assert!(
        format!("{err:#}").contains("too many operations"),
        "{err:#}"
    );
    assert!(
        !rec.episodes.is_empty(),
        "episodes finished before the failure are kept"
    );
}

#[test]
fn the_examples_train() {
    for (name, n, m) in [("final_3v1.rhai", 3, 1), ("iteration0.rhai", 4, 2)] {
        let sc = scenario(n, m);
        let mut reward = CheckedProgram::for_scenario(&example(name), &sc, Limits::default())
            .unwrap()
            .reward();
        let mut rec = Collect::default();
        train(&sc, &mut reward, &small_config(2, 8_000), &mut rec).unwrap();
        assert!(!rec.episodes.is_empty());
        assert_eq!(rec.episodes[0].components.len(), 4, "{name}");
    }
}

#[test]
fn team_helpers_agree_with_the_per_pursuer_ones() {
    let src = "fn reward(s) {
        let d = 0.0;
        let a = s.angles_around(0);
        let c = s.closings(0);
        let g = s.pair_gaps(0);
        let k = 0;
        for i in 0..s.n_pursuers {
            d += abs(a[i] - s.angle_around(0, i)) + abs(c[i] - s.closing(i, 0));
            for j in (i + 1)..s.n_pursuers {
                d += abs(g[k] - abs(s.angle_around(0, i) - s.angle_around(0, j)));
                k += 1;
            }
        }
        #{ diff: d, scaled: 2.0 * c }
    }";
    let program = Program::compile(src, Limits::default()).unwrap();
    for state in sample_states(&scenario(4, 2), 3, 5).unwrap() {
        let out = program.call(&state).unwrap();
        assert_eq!(out.names, ["diff", "scaled"]);
        assert_eq!(out.values[0], 0.0);
    }
}
