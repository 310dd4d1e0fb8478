//! `corral inspect`: what an MCAP recording holds, episode by episode.

use anyhow::Result;
use corral_trainer::record::Recording;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct Args {
    /// The recording (from `corral eval --record` or an evolution run).
    file: PathBuf,
}

pub fn run(a: &Args) -> Result<()> {
    let rec = Recording::read_file(&a.file)?;
    let sc = &rec.scenario.scenario;
    let about = &rec.about;
    println!(
        "{}: {} ({} pursuers, {} evaders, {} obstacles), {} episodes",
        a.file.display(),
        rec.scenario.name,
        sc.pursuers(),
        sc.evaders(),
        sc.obstacles().len(),
        rec.episodes.len()
    );
    println!("actor: {}", about.actor);
    let parts = if about.components.is_empty() {
        "no components".to_string()
    } else {
        about.components.join(", ")
    };
    println!("reward: {} ({parts})", about.reward);
    let (mut steps, mut captures, mut successes) = (0, 0, 0);
    for (k, e) in rec.episodes.iter().enumerate() {
        println!(
            "episode {k}: seed {}, {} steps, {} of {} evaders captured{}",
            e.seed,
            e.steps(),
            e.captures(),
            sc.evaders(),
            if e.success() { ", success" } else { "" }
        );
        steps += e.steps();
        captures += e.captures();
        successes += usize::from(e.success());
    }
    println!(
        "total: {steps} steps, {captures} captures, {successes} of {} episodes successful",
        rec.episodes.len()
    );
    Ok(())
}
