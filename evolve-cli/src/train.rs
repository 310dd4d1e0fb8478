//! `corral train` and `corral eval`: a training run in its own directory with
//! its manifest, records, exported actor and evaluation.

use crate::rag::{default_cache_dir, dense::fnv1a};
use crate::run_dir::train::{EpisodeStats, LearnerSettings, TrainDir, TrainManifest};
use crate::run_dir::{Provenance, write_atomic};
use anyhow::{Context, Result};
use corral_core::{Actor, Init};
use corral_trainer::export::{actor_bytes, parse_team};
use corral_trainer::learn::distill::{DaggerConfig, DaggerRound};
use corral_trainer::learn::qmix::{QmixConfig, train_qmix};
use corral_trainer::learn::run::{Checkpoint, Progress, TrainingLog};
use corral_trainer::learn::train::{TrainConfig, distil, train_from};
use corral_trainer::nn::Mlp;
use corral_trainer::record::{About, Recording};
use corral_trainer::reward::Reward;
use corral_trainer::reward::expert::ExpertReward;
use corral_trainer::reward::program::{CheckedProgram, Limits};
use corral_trainer::scenario_file::NamedScenario;
use corral_trainer::sim::batch::Episode;
use corral_trainer::sim::eval::{self, EvalResult};
use corral_trainer::sim::rollout::Policy;
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// Where progress bars go.
#[derive(Clone, Copy)]
pub enum Bars<'a> {
    /// Nowhere (JSON output, tests).
    Hidden,
    /// Straight to the terminal.
    Terminal,
    /// Into a group of bars (the evolution loop's).
    In(&'a MultiProgress),
}

/// A bar of `len` steps labelled `what`.
pub fn bar(bars: Bars<'_>, len: u64, what: &str) -> ProgressBar {
    let pb = match bars {
        Bars::Hidden => return ProgressBar::hidden(),
        Bars::Terminal => ProgressBar::new(len),
        Bars::In(group) => group.add(ProgressBar::new(len)),
    };
    pb.set_style(
        ProgressStyle::with_template(&format!(
            "{what} {{bar:40}} {{pos}}/{{len}} {{msg}} [{{elapsed}}<{{eta}}]"
        ))
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    pb
}

/// What a failed write to a training record says.
fn writing(path: &Path) -> String {
    format!("writing the training record {}", path.display())
}

struct Records {
    episodes: BufWriter<File>,
    progress: BufWriter<File>,
    /// `checkpoints.jsonl`, made at the first checkpoint (none when
    /// checkpoints are off).
    checkpoints: Option<BufWriter<File>>,
    /// `distill.jsonl`, made at the first round of distillation.
    distill: Option<BufWriter<File>>,
    dir: TrainDir,
    bar: ProgressBar,
}

impl Records {
    /// Writes out every record still buffered: each file is flushed even
    /// when another fails, and the first error is returned.
    fn flush(&mut self) -> std::io::Result<()> {
        let episodes = self.episodes.flush();
        let progress = self.progress.flush();
        let checkpoints = self.checkpoints.as_mut().map_or(Ok(()), Write::flush);
        let distill = self.distill.as_mut().map_or(Ok(()), Write::flush);
        episodes.and(progress).and(checkpoints).and(distill)
    }
}

/// Appends `line` to the record at `path`, creating it at the first line.
fn append(file: &mut Option<BufWriter<File>>, path: &Path, line: &str) -> Result<()> {
    if file.is_none() {
        let f = File::create(path).with_context(|| format!("creating {}", path.display()))?;
        *file = Some(BufWriter::new(f));
    }
    if let Some(w) = file.as_mut() {
        writeln!(w, "{line}")
            .and_then(|()| w.flush())
            .with_context(|| writing(path))?;
    }
    Ok(())
}

impl TrainingLog for Records {
    fn episode(&mut self, env_steps: u64, e: &Episode) -> Result<()> {
        let line = serde_json::to_string(&EpisodeStats::of(env_steps, e))?;
        writeln!(self.episodes, "{line}").with_context(|| writing(&self.dir.episode_stats()))
    }

    fn progress(&mut self, p: &Progress) -> Result<()> {
        writeln!(self.progress, "{}", serde_json::to_string(p)?)
            .and_then(|()| self.progress.flush())
            .with_context(|| writing(&self.dir.progress()))?;
        self.bar.set_position(p.env_steps);
        self.bar.set_message(format!(
            "success {:.0}% critic {:.3} {:.0} steps/s",
            100.0 * p.success_rate,
            p.losses.critic,
            p.env_steps_per_s
        ));
        Ok(())
    }

    fn checkpoint(&mut self, c: &Checkpoint) -> Result<()> {
        let line = serde_json::to_string(c)?;
        append(&mut self.checkpoints, &self.dir.checkpoints(), &line)
    }

    fn distilled(&mut self, round: &DaggerRound) -> Result<()> {
        let line = serde_json::to_string(round)?;
        append(&mut self.distill, &self.dir.distill(), &line)?;
        self.bar.set_message(format!(
            "distilling: {} rows, loss {:.4}, {:.0} labels/s",
            round.samples, round.loss, round.labels_per_s
        ));
        Ok(())
    }
}

/// What `corral train` leaves behind.
pub struct TrainOutcome {
    /// The run directory.
    pub dir: PathBuf,
    /// The exported actor files.
    pub actors: Vec<PathBuf>,
    /// The evaluation of the exported actors.
    pub eval: EvalResult,
    /// Seconds spent training.
    pub train_seconds: f64,
}

/// The reward a run trains with: the built-in expert or a program file.
pub enum RewardChoice {
    /// [`ExpertReward`].
    Expert,
    /// A reward program's path and the program, checked.
    Program(PathBuf, CheckedProgram),
}

impl RewardChoice {
    /// `expert`, or a path to a reward program for `scenario`, read and
    /// checked once.
    pub fn load(spec: &str, scenario: &NamedScenario) -> Result<Self> {
        if spec == "expert" {
            return Ok(Self::Expert);
        }
        let path = PathBuf::from(spec);
        let source = std::fs::read_to_string(&path)
            .with_context(|| format!("reading reward program {spec} (or use `expert`)"))?;
        Self::program(path, &source, scenario)
    }

    /// The program `source`, known as `path`, checked for `scenario`.
    pub fn program(path: PathBuf, source: &str, scenario: &NamedScenario) -> Result<Self> {
        let program = CheckedProgram::for_scenario(source, &scenario.scenario, Limits::default())
            .map_err(|e| anyhow::anyhow!("reward program {}: {e}", path.display()))?;
        Ok(Self::Program(path, program))
    }

    /// `expert`, or the program's path, as manifests record it.
    fn name(&self) -> String {
        match self {
            Self::Expert => "expert".into(),
            Self::Program(path, _) => path.display().to_string(),
        }
    }

    fn build(&self) -> Box<dyn Reward> {
        match self {
            Self::Expert => Box::new(ExpertReward::default()),
            Self::Program(_, program) => Box::new(program.reward()),
        }
    }
}

/// Makes the new run directory `dir`: its manifest (how the run is made,
/// with the learner's settings under `settings.0`), the reward program if
/// there is one, and the records training writes into.
fn open_run(
    scenario: &NamedScenario,
    reward: &RewardChoice,
    run: &TrainDir,
    learner: LearnerSettings,
    bar: ProgressBar,
) -> Result<Records> {
    let dir = run.path();
    anyhow::ensure!(
        !run.manifest().exists(),
        "{} already holds a run: choose another --out",
        dir.display()
    );
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    if let RewardChoice::Program(_, program) = reward {
        write_atomic(&run.reward_program(), program.source().as_bytes())?;
    }
    let manifest = TrainManifest {
        provenance: Provenance::of(scenario)?,
        reward: reward.name(),
        learner,
    };
    write_atomic(
        &run.manifest(),
        serde_json::to_string_pretty(&manifest)?.as_bytes(),
    )?;
    let open = |path: PathBuf| -> Result<BufWriter<File>> {
        let file = File::create(&path).with_context(|| {
            let name = path.file_name().unwrap_or_default().to_string_lossy();
            format!("creating {name}")
        })?;
        Ok(BufWriter::new(file))
    };
    Ok(Records {
        episodes: open(run.episode_stats())?,
        progress: open(run.progress())?,
        checkpoints: None,
        distill: None,
        dir: run.clone(),
        bar,
    })
}

/// Trains a team with `reward` by `cfg.algo`, exports, evaluates on
/// `threads` threads; everything in `dir`.
pub fn team(
    scenario: &NamedScenario,
    reward: &RewardChoice,
    cfg: &TrainConfig,
    dir: &Path,
    trials: usize,
    threads: usize,
    bars: Bars<'_>,
) -> Result<TrainOutcome> {
    let mut reward_fn = reward.build();
    anyhow::ensure!(trials >= 1, "evaluation needs at least one trial");
    // The record and the student's key name the form this game gets.
    let base = cfg.base_for(&scenario.scenario);
    let cfg = &TrainConfig {
        base: Some(base),
        ..cfg.clone()
    };
    let run = TrainDir::new(dir);
    let mut records = open_run(
        scenario,
        reward,
        &run,
        LearnerSettings::Team(cfg.clone()),
        bar(bars, cfg.env_steps, "train"),
    )?;
    let start = std::time::Instant::now();
    let trained = (|| {
        let student = match cfg.init {
            Init::Teacher => Some(student(scenario, cfg, &mut |r| records.distilled(r))?),
            Init::Scratch => None,
        };
        train_from(
            &scenario.scenario,
            reward_fn.as_mut(),
            cfg,
            &mut records,
            student,
        )
    })();
    // Whatever happened, keep every record written so far; a training error
    // is reported before a flush error.
    let flushed = records.flush();
    let learner = trained?;
    flushed.with_context(|| format!("writing the training records in {}", dir.display()))?;
    let train_seconds = start.elapsed().as_secs_f64();
    records.bar.finish_and_clear();

    let run_id = cfg.seed;
    let blobs = learner.bytes(&scenario.scenario, base, run_id)?;
    let mut actors = Vec::new();
    for (i, blob) in blobs.iter().enumerate() {
        let path = run.actor(i, blobs.len());
        write_atomic(&path, blob)?;
        actors.push(path);
    }
    let parsed = parse_team(&blobs)?;
    let eval = evaluate(scenario, Policy::Actors(&parsed), trials, threads, bars)?;
    write_atomic(&run.eval(), serde_json::to_string_pretty(&eval)?.as_bytes())?;
    Ok(TrainOutcome {
        dir: dir.to_path_buf(),
        actors,
        eval,
        train_seconds,
    })
}

/// The student a training from the teacher (`cfg.init = teacher`) starts
/// fine-tuning from, played as it is: the tables' row that shows what
/// fine-tuning adds. Its distillation's rounds (`distill.jsonl`), its actor
/// file and its evaluation on `trials` trials go to the new folder `dir`.
pub fn distilled(
    scenario: &NamedScenario,
    cfg: &TrainConfig,
    dir: &Path,
    trials: usize,
    threads: usize,
) -> Result<EvalResult> {
    anyhow::ensure!(
        cfg.init == Init::Teacher,
        "only a training from the teacher has a distilled student"
    );
    let run = TrainDir::new(dir);
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let mut rounds = None;
    let path = run.distill();
    let mlp = student(scenario, cfg, &mut |r| {
        append(&mut rounds, &path, &serde_json::to_string(r)?)
    })?;
    let base = cfg.base_for(&scenario.scenario);
    let blob = actor_bytes(
        &mlp,
        &scenario.scenario,
        None,
        base,
        Init::Teacher,
        cfg.seed,
    )?;
    write_atomic(&run.actor(0, 1), &blob)?;
    let actor = Actor::parse(&blob)?;
    let eval = evaluate(
        scenario,
        Policy::Actors(std::slice::from_ref(&actor)),
        trials,
        threads,
        Bars::Hidden,
    )?;
    write_atomic(&run.eval(), serde_json::to_string_pretty(&eval)?.as_bytes())?;
    Ok(eval)
}

/// The student `init = "teacher"` starts from, kept between trainings in
/// `students/` of the cache folder (`$CORRAL_CACHE_DIR`, else
/// `~/.cache/corral`): every candidate of an evolution and every learned
/// row of a table distils the same student, since DAgger reads neither the
/// reward nor the learner's other settings, so the first distils it and the
/// rest read it back with its rounds (marked `cached` in `distill.jsonl`).
/// A student is known by the binary that made it (the commit, or for a
/// build from a changed tree the executable's size and time), the scenario,
/// the DAgger settings with the seed it plays with, the base policy (what
/// it learns) and the width; the
/// actor file it is kept in is checksummed, so a corrupt, partial or
/// foreign file only means distilling again.
fn student(
    scenario: &NamedScenario,
    cfg: &TrainConfig,
    log: &mut dyn FnMut(&DaggerRound) -> Result<()>,
) -> Result<Mlp> {
    let game = &scenario.scenario;
    // The seed DAgger plays with, however it was given.
    let dagger = DaggerConfig {
        seed: Some(cfg.dagger.seed.unwrap_or(cfg.seed)),
        ..cfg.dagger.clone()
    };
    let key = fnv1a(&[
        build_identity().as_bytes(),
        format!("{:?}{:?}", game.params(), game.obstacles()).as_bytes(),
        serde_json::to_string(&dagger)?.as_bytes(),
        &cfg.actor_hidden().to_le_bytes(),
        cfg.base_for(game).name().as_bytes(),
    ]);
    let file = default_cache_dir()
        .join("students")
        .join(format!("student-{key:016x}.json"));
    if let Some(kept) = std::fs::read(&file)
        .ok()
        .and_then(|bytes| serde_json::from_slice::<KeptStudent>(&bytes).ok())
        .filter(|k| k.key == format!("{key:016x}"))
        && let Some(mlp) = Actor::parse(&kept.actor)
            .ok()
            .and_then(|a| Mlp::from_actor(&a).ok())
    {
        for round in &kept.rounds {
            log(&DaggerRound {
                cached: true,
                ..*round
            })?;
        }
        return Ok(mlp);
    }
    let mut rounds = Vec::new();
    let mlp = distil(game, cfg, &mut |r| {
        rounds.push(*r);
        log(r)
    })?;
    let kept = KeptStudent {
        key: format!("{key:016x}"),
        rounds,
        actor: actor_bytes(&mlp, game, None, cfg.base_for(game), Init::Teacher, 0)?,
    };
    // Keeping it is only a saving: a full disk or a read-only cache costs
    // the next training the distillation, nothing else.
    if let Some(dir) = file.parent()
        && std::fs::create_dir_all(dir).is_ok()
    {
        let _ = write_atomic(&file, &serde_json::to_vec(&kept)?);
    }
    Ok(mlp)
}

/// A student as [`student`] keeps it.
#[derive(serde::Serialize, serde::Deserialize)]
struct KeptStudent {
    key: String,
    rounds: Vec<DaggerRound>,
    /// The student as a float actor file.
    actor: Vec<u8>,
}

/// What names the code of this binary: its commit when built from a
/// committed tree, else the executable's size and modification time (so a
/// rebuild from a changed tree is another binary).
fn build_identity() -> String {
    let commit = crate::run_dir::commit();
    if commit != "unknown" && !commit.ends_with("-dirty") {
        return commit;
    }
    let exe = std::env::current_exe().and_then(std::fs::metadata);
    match exe {
        Ok(m) => format!(
            "{commit} {} {:?}",
            m.len(),
            m.modified()
                .ok()
                .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
        ),
        Err(_) => format!("{commit} {}", std::process::id()),
    }
}

/// Trains QMIX with `reward` and evaluates its greedy policy; the manifest,
/// episode and progress records and `eval.json` go to `dir` as for MADDPG
/// (QMIX's Q network is not an actor file: it runs on the host only).
pub fn qmix(
    scenario: &NamedScenario,
    reward: &RewardChoice,
    cfg: &QmixConfig,
    dir: &Path,
    trials: usize,
    threads: usize,
) -> Result<EvalResult> {
    let mut reward_fn = reward.build();
    let run = TrainDir::new(dir);
    let mut records = open_run(
        scenario,
        reward,
        &run,
        LearnerSettings::Qmix(cfg.clone()),
        ProgressBar::hidden(),
    )?;
    let trained = train_qmix(&scenario.scenario, reward_fn.as_mut(), cfg, &mut records);
    let flushed = records.flush();
    let policy = trained?;
    flushed.with_context(|| format!("writing the training records in {}", dir.display()))?;
    let eval = eval::evaluate(
        &scenario.scenario,
        Policy::Pilot(&policy),
        trials,
        EVAL_SEED,
        threads,
        &|_| {},
    )?;
    write_atomic(&run.eval(), serde_json::to_string_pretty(&eval)?.as_bytes())?;
    Ok(eval)
}

pub use corral_trainer::sim::eval::EVAL_SEED;

/// Plays the first `episodes` evaluation trials (seeds from [`EVAL_SEED`])
/// with `policy`, logs `reward`'s components, and writes them to `path` as
/// MCAP. Every candidate of a run is recorded on the same seeds, so their
/// recordings show the same starts.
pub fn record(
    scenario: &NamedScenario,
    policy: Policy<'_>,
    reward: &RewardChoice,
    actor: &str,
    episodes: usize,
    path: &Path,
) -> Result<Recording> {
    let mut reward_fn = reward.build();
    let (name, program) = match reward {
        RewardChoice::Expert => ("expert".to_string(), String::new()),
        RewardChoice::Program(p, program) => {
            (p.display().to_string(), program.source().to_string())
        }
    };
    let about = About {
        actor: actor.to_string(),
        reward: name,
        reward_program: program,
        components: Vec::new(),
    };
    let seeds: Vec<u64> = (0..episodes as u64).map(|k| EVAL_SEED + k).collect();
    let rec = Recording::play(scenario, policy, Some(reward_fn.as_mut()), &seeds, about)?;
    rec.write_file(path)?;
    Ok(rec)
}

/// This machine's cores.
#[must_use]
pub fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// Evaluates on `threads` threads with a progress bar; the result does not
/// depend on the number of threads.
pub fn evaluate(
    scenario: &NamedScenario,
    policy: Policy<'_>,
    trials: usize,
    threads: usize,
    bars: Bars<'_>,
) -> Result<EvalResult> {
    let pb = bar(bars, trials as u64, "eval ");
    let r = eval::evaluate(
        &scenario.scenario,
        policy,
        trials,
        EVAL_SEED,
        threads,
        &|k| pb.inc(k as u64),
    )?;
    pb.finish_and_clear();
    Ok(r)
}
