//! `corral demo`: the greedy pursuit baseline, one episode traced.

use super::Evader;
use anyhow::{Context, Result};
use corral_core::{EvaderKind, Scenario, ScenarioParams, Vec2};
use corral_evolve::demo;

#[derive(clap::Args)]
pub struct Args {
    /// Pursuers.
    #[arg(long, default_value_t = 3)]
    pursuers: usize,
    /// Evaders.
    #[arg(long, default_value_t = 1)]
    evaders: usize,
    /// Evader strategy.
    #[arg(long, value_enum, default_value_t = Evader::Greedy)]
    evader: Evader,
    /// Seed of the first episode.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Episodes in the summary.
    #[arg(long, default_value_t = 1000)]
    episodes: usize,
}

pub fn run(a: &Args) -> Result<()> {
    let (pursuers, evaders, seed) = (a.pursuers, a.evaders, a.seed);
    let kind = EvaderKind::from(a.evader);
    let scenario = Scenario::new(&ScenarioParams::new(pursuers, evaders, kind), &[])
        .context("building the scenario")?;
    println!("{pursuers}v{evaders}, {kind:?} evaders, greedy pursuit, seed {seed}");
    let outcome = demo::play(&scenario, seed, |game| {
        let s = game.state();
        let fmt = |ps: &[Vec2]| {
            ps.iter()
                .map(|p| format!("({:+.3},{:+.3})", p.x, p.y))
                .collect::<Vec<_>>()
        };
        println!(
            "step {:2}  pursuers {}  evaders {}  captured {:?}",
            s.step(),
            fmt(s.pursuers()).join(" "),
            fmt(s.evaders()).join(" "),
            s.captured()
        );
    })?;
    println!(
        "episode: {} after {} steps",
        if outcome.success {
            "all captured"
        } else {
            "not captured"
        },
        outcome.steps
    );
    let sum = demo::tally(&scenario, seed, a.episodes)?;
    println!(
        "{} episodes: success {:.1}%, mean capture steps {:.2}",
        sum.episodes,
        100.0 * sum.successes as f64 / sum.episodes.max(1) as f64,
        sum.mean_capture_steps
    );
    Ok(())
}
