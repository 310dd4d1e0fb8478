//! `corral eval` and `corral export`: exported actor files, evaluated over
//! seeded trials or re-exported as int8.

use super::ScenarioArgs;
use anyhow::{Context, Result};
use clap::ValueEnum;
use corral_core::{Actor, BasePolicy, WeightType};
use corral_evolve::train;
use corral_trainer::baselines::aapc::Aapc;
use corral_trainer::baselines::interceptor::Interceptor;
use corral_trainer::baselines::reference::Planner;
use corral_trainer::export::quantize;
use corral_trainer::sim::eval::EvalResult;
use corral_trainer::sim::rollout::{Pilot, Policy};
use std::path::{Path, PathBuf};

#[derive(clap::Args)]
pub struct EvalArgs {
    #[command(flatten)]
    scenario: ScenarioArgs,
    /// Actor file: one shared by the team, or one per pursuer in order.
    #[arg(long, required_unless_present = "baseline")]
    actor: Vec<PathBuf>,
    /// A baseline in place of an actor.
    #[arg(long, value_enum, conflicts_with = "actor")]
    baseline: Option<Baseline>,
    /// Trials.
    #[arg(long, default_value_t = 1000)]
    trials: usize,
    /// Also record the first trials as an MCAP file for Foxglove.
    #[arg(long, value_name = "FILE.mcap")]
    record: Option<PathBuf>,
    /// Trials recorded with --record.
    #[arg(long, default_value_t = 3, requires = "record")]
    record_episodes: usize,
    /// Reward whose components the recording logs: `expert` or a program file.
    #[arg(long, default_value = "expert", requires = "record")]
    reward: String,
    /// Print the result as JSON.
    #[arg(long)]
    json: bool,
}

/// Team policies that are not actor files.
#[derive(Clone, Copy, ValueEnum)]
enum Baseline {
    /// Greedy pursuit (eq. 9): every pursuer at its nearest evader.
    Greedy,
    /// AAPC with artificial potential fields around obstacles.
    AapcApf,
    /// The receding-horizon planner (greedy evaders; the teacher there).
    Planner,
    /// The interceptor (nonlinear evaders; the teacher there).
    Interceptor,
}

impl Baseline {
    /// Its name in the output, and the pilot that flies it (none: greedy).
    fn pilot(
        self,
        scenario: &corral_core::Scenario,
    ) -> Result<(&'static str, Option<Box<dyn Pilot>>)> {
        Ok(match self {
            Self::Greedy => ("greedy pursuit", None),
            Self::AapcApf => ("AAPC + APF", Some(Box::new(Aapc::default()))),
            Self::Planner => ("the planner", Some(Box::new(Planner::new(scenario)))),
            Self::Interceptor => (
                "the interceptor",
                Some(Box::new(Interceptor::new(scenario)?)),
            ),
        })
    }
}

pub fn eval(a: &EvalArgs) -> Result<()> {
    let named = a.scenario.load()?;
    let record = |policy: Policy<'_>, who: &str| -> Result<()> {
        if let Some(path) = &a.record {
            let reward = train::RewardChoice::load(&a.reward, &named)?;
            train::record(&named, policy, &reward, who, a.record_episodes, path)?;
            if !a.json {
                println!(
                    "recorded {} episodes in {}",
                    a.record_episodes,
                    path.display()
                );
            }
        }
        Ok(())
    };
    let (what, result) = if let Some(baseline) = a.baseline {
        let (what, pilot) = baseline.pilot(&named.scenario)?;
        let policy = pilot.as_deref().map_or(Policy::Greedy, Policy::Pilot);
        record(policy, what)?;
        let r = train::evaluate(&named, policy, a.trials, train::cores(), bars(a.json))?;
        (what, r)
    } else {
        let blobs: Vec<Vec<u8>> = a
            .actor
            .iter()
            .map(|p| read_actor(p))
            .collect::<Result<_>>()?;
        let actors: Vec<Actor<'_>> = blobs
            .iter()
            .zip(&a.actor)
            .map(|(b, p)| parse_actor(b, p))
            .collect::<Result<_>>()?;
        let who: Vec<String> = a.actor.iter().map(|p| p.display().to_string()).collect();
        record(Policy::Actors(&actors), &who.join(", "))?;
        let r = train::evaluate(
            &named,
            Policy::Actors(&actors),
            a.trials,
            train::cores(),
            bars(a.json),
        )?;
        let base = |b: BasePolicy| actors.iter().any(|a| a.meta().base == b);
        let what = if base(BasePolicy::Greedy) {
            "actor (residual on greedy pursuit)"
        } else if base(BasePolicy::TargetChoice) {
            "actor (target choice)"
        } else {
            "actor"
        };
        (what, r)
    };
    print_eval(what, &result, a.json)
}

#[derive(clap::Args)]
pub struct ExportArgs {
    /// The actor file: a float actor, or an int8 one for `--quantize int8-wide`.
    actor: PathBuf,
    /// Quantisation; without it the actor is checked and copied as it is.
    #[arg(long, value_enum)]
    quantize: Option<Quantize>,
    /// Output file.
    #[arg(short, long)]
    out: PathBuf,
    /// Calibration scenario, a preset or TOML file (default: the one the
    /// actor records; needed for actors that observe obstacles).
    #[arg(long)]
    scenario: Option<String>,
    /// Episodes to calibrate on.
    #[arg(long, default_value_t = 200)]
    calibration_episodes: usize,
    /// Write the board's actor partition image instead of a bare actor file
    /// (`stm32f405`, `nrf51822`, `mps2-an386`), flashed at the partition's
    /// address without rebuilding the firmware.
    #[arg(long, value_name = "BOARD")]
    partition: Option<String>,
}

#[derive(Clone, Copy, ValueEnum)]
enum Quantize {
    /// TFLite Micro's int8 scheme: per-channel weights, per-tensor activations.
    Int8,
    /// The same int8 values laid out for the Cortex-M4's DSP kernel (weights
    /// stored as int16: about twice the flash, half the instructions).
    Int8Wide,
}

pub fn export(a: &ExportArgs) -> Result<()> {
    let written = match a.quantize {
        None => {
            let blob = read_actor(&a.actor)?;
            parse_actor(&blob, &a.actor)?;
            blob
        }
        Some(Quantize::Int8) => {
            let episodes = a.calibration_episodes;
            let q = quantize::quantize_file(&a.actor, a.scenario.as_deref(), episodes)?;
            println!(
                "int8 actor: {} bytes (float {}), calibrated on {} observations from {episodes} episodes",
                q.bytes.len(),
                q.float_len,
                q.observations
            );
            q.bytes
        }
        Some(Quantize::Int8Wide) => {
            let blob = read_actor(&a.actor)?;
            let int8 = if parse_actor(&blob, &a.actor)?.weight_type() == WeightType::Int8 {
                blob
            } else {
                let episodes = a.calibration_episodes;
                quantize::quantize_file(&a.actor, a.scenario.as_deref(), episodes)?.bytes
            };
            let wide_error = |e| anyhow::anyhow!("widening the int8 actor: {e}");
            let mut wide = vec![0; corral_core::widened_len(&int8).map_err(wide_error)?];
            corral_core::widen_int8_actor(&int8, &mut wide).map_err(wide_error)?;
            println!(
                "wide int8 actor: {} bytes (int8 {})",
                wide.len(),
                int8.len()
            );
            wide
        }
    };
    let written = match &a.partition {
        None => written,
        Some(name) => partition_image(&written, name, &a.out)?,
    };
    std::fs::write(&a.out, &written).with_context(|| format!("writing {}", a.out.display()))
}

/// The partition image of `actor` for the board called `name`, with the
/// line that flashes it.
fn partition_image(actor: &[u8], name: &str, out: &Path) -> Result<Vec<u8>> {
    let Some(board) = corral_core::board(name) else {
        let names: Vec<&str> = corral_core::BOARDS.iter().map(|b| b.name).collect();
        anyhow::bail!(
            "--partition {name}: unknown board; boards: {}",
            names.join(", ")
        );
    };
    let mut image = vec![0; corral_core::partition_len(board)];
    corral_core::write_partition(actor, board, &mut image)
        .map_err(|e| anyhow::anyhow!("--partition {name}: {e}"))?;
    let at = board.partition.origin;
    println!(
        "{name} actor partition: {} bytes at {at:#010x} (actor {} bytes)",
        image.len(),
        actor.len()
    );
    match board.chip {
        Some(chip) => println!(
            "flash it: probe-rs download --chip {chip} --binary-format bin --base-address {at:#010x} {}",
            out.display()
        ),
        None => println!(
            "boot it: qemu-system-arm -machine {} ... -device loader,file={},addr={at:#010x}",
            board.qemu_machine,
            out.display()
        ),
    }
    Ok(image)
}

fn read_actor(path: &Path) -> Result<Vec<u8>> {
    std::fs::read(path).with_context(|| format!("reading actor {}", path.display()))
}

fn parse_actor<'a>(blob: &'a [u8], path: &Path) -> Result<Actor<'a>> {
    Actor::parse(blob).map_err(|e| anyhow::anyhow!("actor {}: {e}", path.display()))
}

/// Bars on the terminal, unless the output is JSON.
pub fn bars(json: bool) -> train::Bars<'static> {
    if json {
        train::Bars::Hidden
    } else {
        train::Bars::Terminal
    }
}

pub fn print_eval(what: &str, r: &EvalResult, json: bool) -> Result<()> {
    if json {
        println!("{}", serde_json::to_string(r)?);
    } else {
        println!(
            "{what}: success {:.1}% [{:.1}, {:.1}] over {} trials, mean capture steps {:.2} [{:.2}, {:.2}], seed {}",
            100.0 * r.success_rate,
            100.0 * r.success_ci[0],
            100.0 * r.success_ci[1],
            r.trials,
            r.mean_capture_steps,
            r.capture_steps_ci[0],
            r.capture_steps_ci[1],
            r.seed
        );
    }
    Ok(())
}
