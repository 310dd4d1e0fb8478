//! Learning from a teacher: DAgger gathers more with every round and each
//! fit lowers the student's error; the result does not depend on the
//! threads; and a student distilled from the planner in 4v2 against greedy
//! evaders sends pursuers after an evader other than their nearest, which
//! greedy pursuit never does.

use corral_core::{BasePolicy, EvaderKind, Evaders, Game, Scenario, State, Vec2};
use corral_trainer::baselines::interceptor::Interceptor;
use corral_trainer::baselines::reference::Planner;
use corral_trainer::learn::distill::{DaggerConfig, DaggerRound, Teacher, dagger, teacher_for};
use corral_trainer::nn::{Mlp, Tape};
use corral_trainer::scenario_file::load;
use corral_trainer::sim::rollout::Pilot;

fn four_v_two() -> Scenario {
    load("4v2", Some(EvaderKind::Greedy)).unwrap().scenario
}

fn distil(cfg: &DaggerConfig, threads: usize) -> (Mlp, Vec<DaggerRound>) {
    let mut rounds = Vec::new();
    let mlp = dagger(
        &four_v_two(),
        &Teacher::Commands(Box::new(Planner::new(&four_v_two()))),
        cfg,
        64,
        7,
        threads,
        &mut |r| {
            rounds.push(*r);
            Ok(())
        },
    )
    .unwrap();
    (mlp, rounds)
}

#[test]
fn each_round_gathers_more_and_each_fit_lowers_the_error() {
    let cfg = dagger_of(3, 8, 5);
    let (_, rounds) = distil(&cfg, 2);
    assert_eq!(rounds.len(), 3);
    for w in rounds.windows(2) {
        assert!(w[1].samples > w[0].samples, "{rounds:?}");
    }
    for r in &rounds {
        assert!(r.loss < r.loss_before, "{rounds:?}");
        assert!(r.labels_per_s > 0.0 && r.seconds > 0.0);
    }
    // The planner flies the first round: it catches every pair.
    assert_eq!(rounds[0].success_rate, 1.0, "{rounds:?}");
}

#[test]
fn the_student_does_not_depend_on_the_threads() {
    let cfg = dagger_of(2, 6, 2);
    let (one, _) = distil(&cfg, 1);
    let (two, _) = distil(&cfg, 2);
    assert_eq!(one.params, two.params);
}

#[test]
fn a_setting_that_cannot_work_is_named() {
    for (cfg, field) in [
        (
            DaggerConfig {
                rounds: 0,
                ..DaggerConfig::default()
            },
            "`dagger.rounds`",
        ),
        (
            DaggerConfig {
                batch: 0,
                ..DaggerConfig::default()
            },
            "`dagger.batch`",
        ),
        (
            DaggerConfig {
                lr: f32::NAN,
                ..DaggerConfig::default()
            },
            "`dagger.lr`",
        ),
    ] {
        let err = dagger(
            &four_v_two(),
            &Teacher::Commands(Box::new(Planner::new(&four_v_two()))),
            &cfg,
            8,
            0,
            1,
            &mut |_| Ok(()),
        )
        .err()
        .unwrap()
        .to_string();
        assert!(err.contains(field), "{err}");
    }
}

#[test]
fn nonlinear_evaders_are_taught_by_the_interceptor() {
    let s = load("4v2", Some(EvaderKind::Nonlinear)).unwrap().scenario;
    let Teacher::Commands(teacher) = teacher_for(&s, BasePolicy::None).unwrap() else {
        panic!("the interceptor teaches commands");
    };
    let direct = Interceptor::new(&s).unwrap();
    let mut evaders = Evaders::for_scenario(&s);
    let mut state = State::reset(&s, &mut evaders, 5).unwrap();
    let (mut a, mut b) = ([Vec2::ZERO; 4], [Vec2::ZERO; 4]);
    for _ in 0..3 {
        teacher.act(&s, &state, &mut a).unwrap();
        direct.act(&s, &state, &mut b).unwrap();
        assert_eq!(a, b);
        corral_core::step(&s, &mut state, &mut evaders, &a).unwrap();
    }
}

/// Share of the pursuer-steps, with both evaders free, in which a pursuer
/// heads closer to an evader other than its nearest, and the share of the
/// episodes that end in success.
fn split_share(scenario: &Scenario, fly: &mut dyn FnMut(&Game<'_>, &mut [Vec2])) -> (f64, f64) {
    let n = scenario.pursuers();
    let (mut split, mut all, mut successes) = (0usize, 0usize, 0usize);
    for seed in 0..40 {
        let mut game = Game::new(scenario, 1_000 + seed).unwrap();
        let mut actions = vec![Vec2::ZERO; n];
        while !game.state().done() {
            fly(&game, &mut actions);
            let s = game.state();
            if s.captured().iter().all(|c| !c) {
                for (p, a) in s.pursuers().iter().zip(&actions) {
                    let towards: Vec<f32> = s
                        .evaders()
                        .iter()
                        .map(|e| a.dot((*e - *p).normalize_or_zero()))
                        .collect();
                    let nearest = (0..towards.len())
                        .min_by(|i, j| {
                            let (di, dj) = (s.evaders()[*i] - *p, s.evaders()[*j] - *p);
                            di.length().total_cmp(&dj.length())
                        })
                        .unwrap();
                    all += 1;
                    split += usize::from(towards.iter().any(|t| *t > towards[nearest]));
                }
            }
            game.step(&actions).unwrap();
        }
        successes += usize::from(game.state().success());
    }
    (split as f64 / all as f64, successes as f64 / 40.0)
}

#[test]
fn a_distilled_student_splits_the_team_where_greedy_pursuit_does_not() {
    let scenario = four_v_two();
    let cfg = dagger_of(6, 60, 10);
    let (student, _) = distil(&cfg, 2);
    let (greedy, _) = split_share(&scenario, &mut |game, actions| {
        corral_core::GreedyPursuit::default()
            .act(&scenario, game.state(), actions)
            .unwrap();
    });
    let d = corral_core::ObservationLayout::for_scenario(&scenario).len();
    let mut obs = vec![0.0; scenario.pursuers() * d];
    let mut tape = Tape::default();
    let (learned, success) = split_share(&scenario, &mut |game, actions| {
        game.observe_team(&mut obs).unwrap();
        let mu = student.forward(&obs, actions.len(), &mut tape);
        for (a, m) in actions.iter_mut().zip(mu.chunks_exact(2)) {
            *a = corral_core::clamp_to_unit_disk(Vec2::new(m[0], m[1]));
        }
    });
    eprintln!(
        "heading for another evader: greedy pursuit {greedy:.3}, student {learned:.3} \
         (success {success:.3})"
    );
    assert!(
        greedy < 0.01,
        "greedy pursuit heads for another evader in {greedy:.3} of steps"
    );
    assert!(
        learned > 0.05,
        "the student heads for another evader in only {learned:.3} of steps"
    );
    // Not by flying anywhere: it still catches both evaders.
    assert!(
        success >= 0.8,
        "the student succeeds in {success:.3} of 40 episodes"
    );
}

#[test]
fn fine_tuning_starts_from_the_distilled_student_and_the_settings_are_checked() {
    use corral_trainer::learn::train::{Learner, TrainConfig};
    let scenario = four_v_two();
    let cfg = short_training(Some(BasePolicy::None), dagger_of(2, 6, 2));
    let (team, log) = train_expert(&scenario, &cfg);
    let team = team.unwrap();
    assert_eq!(log.0.len(), 2, "every round is logged before training");
    // The same run again gives the same actor.
    let again = train_expert(&scenario, &cfg).0;
    let bytes = |t: &corral_trainer::export::Team| t.bytes(&scenario, BasePolicy::None, 0).unwrap();
    assert_eq!(bytes(&team), bytes(&again.unwrap()));
    // With checkpoints, the distilled student is the first, before any
    // update: fine-tuning must fly fewer steps to replace it.
    let checked = TrainConfig {
        checkpoint_every: 200,
        checkpoint_trials: 10,
        ..cfg.clone()
    };
    let (trained, log) = train_expert(&scenario, &checked);
    trained.unwrap();
    let at: Vec<u64> = log.1.iter().map(|c| c.env_steps).collect();
    assert!(at.len() >= 3 && at[0] == 0 && at[1] > 0, "{at:?}");
    assert!(log.1[0].best);

    let refused = |cfg: &TrainConfig| train_expert(&scenario, cfg).0.err().unwrap().to_string();
    let residual = TrainConfig {
        base: Some(BasePolicy::Greedy),
        ..cfg.clone()
    };
    assert!(
        refused(&residual).contains("`base`"),
        "{}",
        refused(&residual)
    );
    // MADDPG starts from the same student: its checkpoint 0 flies as
    // MAPPO's did.
    let maddpg = TrainConfig {
        algo: Learner::Maddpg,
        warmup: 200,
        envs: 8,
        ..checked.clone()
    };
    let (trained, maddpg_log) = train_expert(&scenario, &maddpg);
    trained.unwrap();
    let fits = |l: &Rounds| l.0.iter().map(|r| (r.samples, r.loss)).collect::<Vec<_>>();
    assert_eq!(fits(&maddpg_log), fits(&log), "the same distillation");
    let first = |l: &Rounds| (l.1[0].env_steps, l.1[0].success_rate, l.1[0].steps_all);
    assert_eq!(first(&maddpg_log), first(&log));
}

#[test]
fn a_target_choice_is_distilled_fine_tuned_and_flown_from_its_file() {
    use corral_core::{Actor, STARTS_FORMAT_VERSION, Starts};
    use corral_trainer::learn::distill::Init;
    use corral_trainer::learn::train::{Learner, TrainConfig};
    let scenario = four_v_two();
    assert!(matches!(
        teacher_for(&scenario, BasePolicy::TargetChoice),
        Ok(Teacher::Targets(_))
    ));
    let nonlinear = load("4v2", Some(EvaderKind::Nonlinear)).unwrap().scenario;
    let err = teacher_for(&nonlinear, BasePolicy::TargetChoice)
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("greedy evaders"), "{err}");

    let cfg = TrainConfig {
        checkpoint_every: 200,
        checkpoint_trials: 10,
        // Left out, the base policy of a game with two greedy evaders is
        // the target choice.
        ..short_training(None, dagger_of(4, 40, 10))
    };
    let (team, log) = train_expert(&scenario, &cfg);
    let team = team.unwrap();
    // DAgger: more rows every round, and each fit lowers the cross-entropy.
    assert_eq!(log.0.len(), 4);
    for w in log.0.windows(2) {
        assert!(w[1].samples > w[0].samples, "{:?}", log.0);
    }
    for r in &log.0 {
        assert!(r.loss < r.loss_before, "{:?}", log.0);
    }
    // Fine-tuning ran from the student, checkpoint 0.
    assert!(log.1.len() >= 3 && log.1[0].env_steps == 0, "{:?}", log.1);

    let blobs = team.bytes(&scenario, BasePolicy::TargetChoice, 0).unwrap();
    let actor = Actor::parse(&blobs[0]).unwrap();
    // The host records the game's starts, so the file is version 7.
    assert_eq!(actor.format_version(), STARTS_FORMAT_VERSION);
    assert_eq!(
        actor.meta().scenario.starts,
        Some(Starts::of(scenario.params()))
    );
    assert_eq!(
        (actor.meta().base, actor.meta().init, actor.output_len()),
        (BasePolicy::TargetChoice, Init::Teacher, 2)
    );
    let d = actor.observation_len();
    let (mut obs, mut scratch) = (vec![0.0; d], vec![0.0; actor.scratch_len()]);
    let (learned, success) = split_share(&scenario, &mut |game, actions| {
        for (i, a) in actions.iter_mut().enumerate() {
            game.observe(i, &mut obs).unwrap();
            *a = actor.act(&obs, &mut scratch).unwrap();
        }
    });
    eprintln!("target choice: heading for another evader {learned:.3}, success {success:.3}");
    assert!(
        learned > 0.05,
        "the actor heads for another evader in only {learned:.3} of steps"
    );
    assert!(
        success >= 0.8,
        "the actor succeeds in {success:.3} of 40 episodes"
    );

    // MADDPG's deterministic actor cannot take a discrete choice.
    let maddpg = TrainConfig {
        algo: Learner::Maddpg,
        base: Some(BasePolicy::TargetChoice),
        ..cfg.clone()
    };
    let err = train_expert(&scenario, &maddpg)
        .0
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("`base`") && err.contains("mappo"), "{err}");
}

/// DAgger's defaults but for `rounds` rounds of `episodes` episodes, each
/// fitted over `epochs` epochs.
fn dagger_of(rounds: usize, episodes: usize, epochs: usize) -> DaggerConfig {
    DaggerConfig {
        rounds,
        episodes,
        epochs,
        ..DaggerConfig::default()
    }
}

/// 400 transitions of MAPPO (8 games of 25 steps) from a student distilled
/// with `dagger`, on `base`, seed 3, without checkpoints.
fn short_training(
    base: Option<BasePolicy>,
    dagger: DaggerConfig,
) -> corral_trainer::learn::train::TrainConfig {
    let mut cfg = corral_trainer::learn::train::TrainConfig {
        seed: 3,
        init: corral_trainer::learn::distill::Init::Teacher,
        base,
        env_steps: 400,
        checkpoint_every: 0,
        dagger,
        ..Default::default()
    };
    cfg.mappo.envs = 8;
    cfg.mappo.rollout = 25;
    cfg
}

/// Trains `cfg` on `scenario` with the expert reward: the team (or why
/// not), and what the run reported.
fn train_expert(
    scenario: &Scenario,
    cfg: &corral_trainer::learn::train::TrainConfig,
) -> (anyhow::Result<corral_trainer::export::Team>, Rounds) {
    let mut log = Rounds::default();
    let team = corral_trainer::learn::train::train(
        scenario,
        &mut corral_trainer::reward::expert::ExpertReward::default(),
        cfg,
        &mut log,
    );
    (team, log)
}

/// Keeps the distillation rounds and the checkpoints a training run reports.
#[derive(Default)]
struct Rounds(
    Vec<DaggerRound>,
    Vec<corral_trainer::learn::run::Checkpoint>,
);

impl corral_trainer::learn::run::TrainingLog for Rounds {
    fn episode(&mut self, _: u64, _: &corral_trainer::sim::batch::Episode) -> anyhow::Result<()> {
        Ok(())
    }
    fn progress(&mut self, _: &corral_trainer::learn::run::Progress) -> anyhow::Result<()> {
        Ok(())
    }
    fn distilled(&mut self, round: &DaggerRound) -> anyhow::Result<()> {
        self.0.push(*round);
        Ok(())
    }
    fn checkpoint(&mut self, c: &corral_trainer::learn::run::Checkpoint) -> anyhow::Result<()> {
        self.1.push(*c);
        Ok(())
    }
}
