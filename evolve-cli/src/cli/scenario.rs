//! `corral scenario`: the shipped games, and any game as the scenario file
//! that plays it (a starting point for a custom one).

use super::ScenarioArgs;
use anyhow::Result;

#[derive(clap::Args)]
pub struct Args {
    /// List the presets instead of printing one.
    #[arg(long)]
    list: bool,
    #[command(flatten)]
    scenario: ScenarioArgs,
}

pub fn run(a: &Args) -> Result<()> {
    if a.list {
        for p in corral_core::PRESETS {
            println!(
                "{}: {}v{}, {}",
                p.name, p.params.pursuers, p.params.evaders, p.about
            );
        }
        return Ok(());
    }
    print!("{}", a.scenario.load()?.to_toml()?);
    Ok(())
}
