use super::genes::prefix_functions;
use super::*;
use crate::run_dir::evolve::Parent;

#[test]
fn literals_and_renames() {
    let code = "fn near(s) { 0.5 }\nfn reward(s) { // 9.0\n  let x = near(s) * 2.0 + s.near(1) + v2;\n  #{ a: x } }";
    let lits: Vec<&str> = float_literals(code)
        .iter()
        .map(|(a, b)| &code[*a..*b])
        .collect();
    assert_eq!(lits, ["0.5", "2.0"]);
    let renamed = prefix_functions(code, "c1_");
    assert!(renamed.contains("fn c1_near(s)") && renamed.contains("fn c1_reward(s)"));
    assert!(renamed.contains("c1_near(s) * 2.0") && renamed.contains("s.near(1)"));
}

/// A retrieved chunk holding `code`.
fn chunk(id: &str, heading: &str, code: &str) -> Knowledge {
    Knowledge {
        id: id.into(),
        heading: heading.into(),
        text: format!("Why.\n```rhai\n{code}\n```\n"),
    }
}

/// A closing term and a capture bonus, as retrieved.
fn closing_and_capture() -> [Knowledge; 2] {
    [
        chunk(
            "t/closing",
            "Distance closing",
            "fn reward(s) { let out = []; for i in 0..s.n_pursuers { out.push(5.0 * s.closing(i, 0)); } #{ distance: out } }",
        ),
        chunk(
            "t/capture",
            "Capture bonus",
            "fn reward(s) { #{ capture: 250.0 * s.captures_now } }",
        ),
    ]
}

/// Component `id` at weight 1.
fn gene(id: &str) -> Gene {
    Gene {
        id: id.into(),
        weight: 1.0,
        tweak: None,
    }
}

fn parent(genes: &[Gene], lib: &[Component], success: f64, shares: &[(&str, f64)]) -> Parent {
    let components = shares
        .iter()
        .map(|&(name, share)| crate::run_dir::evolve::ComponentStats {
            name: name.into(),
            samples: vec![],
            max: 1.0,
            mean: 1.0,
            min: 1.0,
            sparsity: 0.5,
            share,
            relative_std: 0.5,
        })
        .collect();
    Parent {
        label: "iter-00/cand-0".into(),
        source: compose(lib, genes, &[]).unwrap(),
        genome: Some(serde_json::to_value(genes).unwrap()),
        eval: corral_trainer::sim::eval::EvalResult {
            trials: 100,
            successes: (100.0 * success) as usize,
            success_rate: success,
            success_ci: [success, success],
            mean_capture_steps: 30.0,
            capture_steps_ci: [30.0, 30.0],
            seed: 0,
            contacts_per_trial: 0.0,
            bunched_share: 0.0,
        },
        analysis: crate::run_dir::evolve::Analysis {
            components,
            ..Default::default()
        },
    }
}

#[test]
fn under_a_target_choice_no_term_pays_a_pursuer_for_closing() {
    let sc = corral_trainer::scenario_file::load("4v2", Some(corral_core::EvaderKind::Greedy))
        .unwrap()
        .scenario;
    let d = Offline::new(&sc, BasePolicy::TargetChoice).unwrap();
    let [closing, bonus] = closing_and_capture();
    let time = chunk("t/time", "Time penalty", "fn reward(s) { #{ time: -0.1 } }");
    let pair = chunk(
        "t/pair",
        "Balanced pair assignment",
        "fn reward(s) { let out = []; for i in 0..s.n_pursuers { out.push(-s.distance(i, i % 2)); } #{ pair: out } }",
    );
    let lib = d.library(&[closing, bonus, time, pair]);
    let ids: Vec<&str> = lib.iter().map(|c| c.id.as_str()).collect();
    assert_eq!(ids, ["t/capture", "t/time"]);
    let (genes, note) = d.first_generation(&lib, 0);
    assert_eq!(genes, [gene("t/capture"), gene("t/time")], "{note}");
    // A time cost holding most of the reward is not halved for
    // outweighing a closing term there is none of, and no edit brings
    // one in.
    let p = parent(&genes, &lib, 0.9, &[("capture", 0.3), ("time", 0.7)]);
    let props = d.proposals(&lib, &genes, &p, std::slice::from_ref(&genes));
    assert!(
        props.iter().all(|(_, why)| !why.contains("outweigh")),
        "{props:?}"
    );
    let mut rng = Rng::new(5);
    for _ in 0..50 {
        let (g, _) = d.random_edit(&lib, &genes, &mut rng);
        assert!(
            g.iter().all(|x| x.id != "t/closing" && x.id != "t/pair"),
            "{g:?}"
        );
    }
    // Without retrieval, or where it gave only terms for closing: the
    // basic capture bonus and time cost.
    for knowledge in [vec![], vec![closing_and_capture()[0].clone()]] {
        let basic = d.library(&knowledge);
        let ids: Vec<&str> = basic.iter().map(|c| c.id.as_str()).collect();
        assert_eq!(ids, ["basic/capture", "basic/time"]);
    }
    let only_capture = d.library(&[closing_and_capture()[1].clone()]);
    let ids: Vec<&str> = only_capture.iter().map(|c| c.id.as_str()).collect();
    assert_eq!(ids, ["t/capture", "basic/time"]);
    // The command-giving actor still starts from the closing term.
    let command = Offline::new(&sc, BasePolicy::None).unwrap();
    let lib = command.library(&closing_and_capture());
    let (genes, _) = command.first_generation(&lib, 0);
    assert_eq!(genes, [gene("t/closing"), gene("t/capture")]);
}

#[test]
fn a_capture_bonus_that_drowns_the_dense_terms_is_shrunk_or_dropped() {
    let sc = corral_trainer::scenario_file::load("4v2", Some(corral_core::EvaderKind::Nonlinear))
        .unwrap()
        .scenario;
    let d = Offline::new(&sc, BasePolicy::None).unwrap();
    let closing = chunk(
        "t/closing",
        "Distance closing",
        "fn reward(s) { let out = []; for i in 0..s.n_pursuers { out.push(5.0 * s.closing(i, 0)); } #{ distance: out } }",
    );
    let bonus = chunk(
        "t/capture",
        "Capture bonus",
        "fn reward(s) { #{ capture: 250.0 * s.captures_now } }",
    );
    let lib = d.library(&[closing.clone(), bonus.clone()]);
    let (genes, _) = d.first_generation(&lib, 0);
    assert_eq!(genes.len(), 2);
    let tried = vec![genes.clone()];

    // 95% of the magnitude and a low capture rate: shrink to a tenth, or
    // drop; never double.
    let p = parent(&genes, &lib, 0.6, &[("capture", 0.95), ("distance", 0.05)]);
    let props = d.proposals(&lib, &genes, &p, &tried);
    let capture = |g: &[Gene]| g.iter().find(|x| x.id == "t/capture").map(|x| x.weight);
    let f = capture(&props[0].0).unwrap();
    assert!((f - 0.05 / (9.0 * 0.95)).abs() < 1e-12, "{f}");
    assert!(props[0].1.contains("drowns"), "{}", props[0].1);
    assert_eq!(capture(&props[1].0), None);
    assert!(props[1].0.iter().any(|g| g.id == "t/closing"));
    assert!(!props.iter().any(|(_, why)| why.contains("x2")));

    // Once dropped, a low capture rate does not bring it back.
    let dropped = props[1].0.clone();
    let p = parent(&dropped, &lib, 0.6, &[("distance", 1.0)]);
    let props = d.proposals(&lib, &dropped, &p, &tried);
    assert!(props.iter().all(|(g, _)| capture(g).is_none()));
    // Nor is a lone component halved for dominating.
    assert!(
        !props.iter().any(|(_, why)| why.contains("dominates")),
        "{props:?}"
    );

    // Three quarters is still too much.
    let p = parent(&genes, &lib, 0.99, &[("capture", 0.75), ("distance", 0.25)]);
    let props = d.proposals(&lib, &genes, &p, &tried);
    assert!(props[0].1.contains("drowns"), "{}", props[0].1);

    // With a time penalty that would outweigh the closing term once the
    // bonus is gone, dropping both is offered too; without the bonus, the
    // penalty is halved.
    let lib = d.library(&[
        closing,
        bonus,
        chunk("t/time", "Time penalty", "fn reward(s) { #{ time: -0.1 } }"),
    ]);
    let three = vec![gene("t/closing"), gene("t/capture"), gene("t/time")];
    let p = parent(
        &three,
        &lib,
        0.6,
        &[("capture", 0.95), ("distance", 0.02), ("time", 0.03)],
    );
    let props = d.proposals(&lib, &three, &p, &tried);
    assert_eq!(props[2].0, vec![gene("t/closing")], "{props:?}");
    let two = vec![gene("t/closing"), gene("t/time")];
    let p = parent(&two, &lib, 0.6, &[("distance", 0.4), ("time", 0.6)]);
    let props = d.proposals(&lib, &two, &p, &tried);
    let time = props[0].0.iter().find(|g| g.id == "t/time").unwrap();
    assert_eq!(time.weight, 0.5, "{props:?}");

    // A bonus holding under half the magnitude is doubled when captures
    // are rare.
    let p = parent(&genes, &lib, 0.6, &[("capture", 0.45), ("distance", 0.55)]);
    let props = d.proposals(&lib, &genes, &p, &tried);
    assert_eq!(capture(&props[0].0), Some(2.0));
}

#[test]
fn a_revision_drops_what_the_review_blames_and_does_not_repeat_itself() {
    use crate::run_dir::evolve::{Review, ReviewStep, StepVerdict};
    let [closing, capture] = closing_and_capture();
    let knowledge = [
        closing,
        capture,
        chunk(
            "t/spacing",
            "Even spacing",
            "fn reward(s) { #{ spacing: 0.1 * s.closing(0, 0) } }",
        ),
    ];
    let sc = corral_trainer::scenario_file::load("3v1", None)
        .unwrap()
        .scenario;
    let d = Offline::new(&sc, BasePolicy::None).unwrap();
    let lib = d.library(&knowledge);
    let review = Review {
        reviewer: "offline".into(),
        passed: false,
        steps: vec![StepVerdict {
            step: ReviewStep::Task,
            passed: false,
            notes: vec!["hovering pays more than catching.".into()],
            blamed: vec!["spacing".into(), "capture".into()],
        }],
        incentive: None,
        reply: None,
        unreadable: None,
    };
    let genes = vec![gene("t/closing"), gene("t/capture"), gene("t/spacing")];
    let mut rng = Rng::new(1);
    // The blamed formation term goes; the capture bonus stays.
    let (out, note) = d.revise(&lib, &genes, &review, &[], &mut rng);
    assert_eq!(out, vec![gene("t/closing"), gene("t/capture")]);
    assert!(
        note.contains("`t/spacing`") && note.contains("step 3 (the task)"),
        "{note}"
    );
    // Once that revision has been tried, the next one differs.
    let (again, note) = d.revise(&lib, &genes, &review, std::slice::from_ref(&out), &mut rng);
    assert_ne!(again, out, "{note}");
    assert!(note.contains("tried already"), "{note}");
}

#[test]
fn formation_goes_with_the_bonus_and_several_evaders_get_an_assignment_term() {
    let [closing, capture] = closing_and_capture();
    let knowledge = [
        closing,
        capture,
        chunk(
            "t/surround",
            "Surround term",
            "fn reward(s) { #{ surround: 0.1 * s.closing(0, 0) } }",
        ),
        chunk(
            "t/assign",
            "Balanced pair assignment",
            "fn reward(s) { let out = []; for i in 0..s.n_pursuers { out.push(2.0 * s.closing(i, 0)); } #{ assigned: out } }",
        ),
    ];
    let ids = |g: &[Gene]| g.iter().map(|x| x.id.clone()).collect::<Vec<_>>();
    let load = |name: &str| {
        corral_trainer::scenario_file::load(name, Some(corral_core::EvaderKind::Greedy))
            .unwrap()
            .scenario
    };
    for (name, evaders) in [("3v1", 1), ("4v2", 2)] {
        let d = Offline::new(&load(name), BasePolicy::None).unwrap();
        let lib = d.library(&knowledge);
        assert_eq!(lib.len(), 4, "{name}");
        let genes = vec![gene("t/closing"), gene("t/capture"), gene("t/surround")];
        let tried = vec![genes.clone()];
        let p = parent(
            &genes,
            &lib,
            0.99,
            &[("capture", 0.9), ("distance", 0.05), ("surround", 0.05)],
        );
        let props = d.proposals(&lib, &genes, &p, &tried);
        // The drowning bonus is dropped together with the formation term.
        let dropped = props
            .iter()
            .find(|(_, why)| why.starts_with("component removed"))
            .unwrap();
        assert_eq!(ids(&dropped.0), ["t/closing"], "{name}");
        assert!(dropped.1.contains("formation"), "{}", dropped.1);
        // Without a bonus no formation term is proposed, even when slow
        // or bunched.
        let closing = vec![gene("t/closing")];
        let mut p = parent(&closing, &lib, 0.99, &[("distance", 1.0)]);
        p.eval.bunched_share = 0.5;
        let props = d.proposals(&lib, &closing, &p, &tried);
        assert!(
            props
                .iter()
                .all(|(g, _)| !ids(g).contains(&"t/surround".to_string())),
            "{name}: {props:?}"
        );
        // With two evaders the assignment term replaces the closing one.
        let assigned: Vec<_> = props
            .iter()
            .filter(|(g, _)| ids(g).contains(&"t/assign".to_string()))
            .collect();
        if evaders == 1 {
            assert!(assigned.is_empty(), "{assigned:?}");
        } else {
            assert_eq!(ids(&assigned[0].0), ["t/assign"]);
            assert!(assigned[0].1.contains("2 evaders"), "{}", assigned[0].1);
        }
    }
}

#[test]
fn kinds_from_names() {
    assert_eq!(
        kind_of("Capture bonus with a finisher share capture"),
        Kind::Capture
    );
    assert_eq!(kind_of("Eq. 10 surround term surround"), Kind::Formation);
    assert_eq!(
        kind_of("Distance closing per pursuer distance"),
        Kind::Closing
    );
    assert_eq!(
        kind_of("Time, timeout and idling penalties time"),
        Kind::Time
    );
}
