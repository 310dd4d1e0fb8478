//! `--executor ray` and `--executor slurm` against real clusters on this
//! machine: a one-node Ray head (`scripts/ray-cluster`, loopback, token
//! auth) and a one-node Slurm cluster (`scripts/slurm-cluster`), started here
//! if they are not up (`scripts/test` stops them). Training is deterministic
//! per seed, so a run on either cluster must leave the very bytes of the same
//! run on this machine's threads; and the faults a cluster brings (a worker
//! that fails, a job cut short, a coordinator killed or interrupted, a
//! cluster that cannot be used) must each end as they are documented to.

mod common;

use common::bin::fails;
use common::watch::Hold;
use common::{Reply, Server};
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// `KEY=VALUE` pairs a cluster script prints when the cluster is up.
fn start(script: &str) -> BTreeMap<String, String> {
    let out = Command::new(root().join("scripts").join(script))
        .arg("start")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{script} start: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout)
        .split_whitespace()
        .filter_map(|kv| kv.split_once('='))
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect()
}

/// The Ray head: (address, token file).
fn ray() -> &'static (String, String) {
    static RAY: OnceLock<(String, String)> = OnceLock::new();
    RAY.get_or_init(|| {
        let env = start("ray-cluster");
        (env["RAY_ADDRESS"].clone(), env["RAY_TOKEN_FILE"].clone())
    })
}

/// The Slurm cluster's `SLURM_CONF`.
fn slurm() -> &'static str {
    static SLURM: OnceLock<String> = OnceLock::new();
    SLURM.get_or_init(|| start("slurm-cluster")["SLURM_CONF"].clone())
}

fn scratch(name: &str) -> PathBuf {
    common::bin::temp_dir(&format!("cluster-{name}"))
}

/// Settings of the small runs: 2 generations of 2 candidates. The review is
/// off: these tests are about where candidates train, and the offline review
/// turns a candidate away for good when it sends its program back a third
/// time, which some seeds hit (of 189 seeds of this run, 99 sent a
/// second-generation program back once and 12 twice).
fn config(dir: &Path, env_steps: u64) -> PathBuf {
    common::bin::evolve_config(
        &dir.join(format!("evolve-{env_steps}.toml")),
        "trials = 20\nworkers = 2\nreview = \"off\"\n",
        env_steps,
    )
}

/// `corral evolve` of the small run into `dir/name` with `extra` flags.
/// Each run names its cluster jobs with an id of its own, so runs of equal
/// seeds (of this process, or of an earlier one on the same Ray head) never
/// share a job.
fn evolve(dir: &Path, name: &str, (env_steps, seed): Budget, extra: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_corral"));
    c.args(["evolve", "--seed", &seed.to_string(), "--config"])
        .arg(config(dir, env_steps))
        .arg("--out")
        .arg(dir.join(name))
        .args(extra)
        .env("SLURM_CONF", slurm())
        .env_remove("RAY_AUTH_TOKEN")
        .env_remove("RAY_ADDRESS");
    c
}

fn ray_flags() -> Vec<String> {
    let (address, token) = ray();
    [
        "--executor",
        "ray",
        "--ray-address",
        address,
        "--ray-token-file",
        token,
    ]
    .map(String::from)
    .to_vec()
}

fn slurm_flags(spool: &Path) -> Vec<String> {
    vec![
        "--executor".into(),
        "slurm".into(),
        "--slurm-dir".into(),
        spool.display().to_string(),
    ]
}

fn flags(v: &[String]) -> Vec<&str> {
    v.iter().map(String::as_str).collect()
}

fn ok(out: &Output) -> String {
    assert!(
        out.status.success(),
        "corral failed ({}):\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn read_json(path: &Path) -> Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap()
}

/// `v` without its `dir` and `train_seconds` fields, at any depth.
fn strip(v: &mut Value) {
    match v {
        Value::Object(m) => {
            m.remove("dir");
            m.remove("train_seconds");
            m.values_mut().for_each(strip);
        }
        Value::Array(a) => a.iter_mut().for_each(strip),
        _ => {}
    }
}

/// Every actor file and evaluation under `dir`, by relative path, and the
/// run's outcome.
fn results(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    fn walk(root: &Path, dir: &Path, out: &mut BTreeMap<PathBuf, Vec<u8>>) {
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                walk(root, &p, out);
            } else {
                let name = p.file_name().unwrap().to_string_lossy();
                if name.ends_with(".crla") || name == "eval.json" || name == "outcome.json" {
                    let rel = p.strip_prefix(root).unwrap().to_path_buf();
                    let mut bytes = std::fs::read(&p).unwrap();
                    if name == "outcome.json" {
                        // Less the run's own folder and the timings.
                        let mut v: Value = serde_json::from_slice(&bytes).unwrap();
                        strip(&mut v);
                        bytes = serde_json::to_vec(&v).unwrap();
                    }
                    out.insert(rel, bytes);
                }
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(dir, dir, &mut out);
    out
}

/// Transitions per candidate and the run's seed.
type Budget = (u64, u64);

/// A run of seed `seed` whose candidates train in about a second each.
fn small(seed: u64) -> Budget {
    (3000, seed)
}

/// The same run on this machine's threads, beside `run`.
fn local(run: &Path, budget: Budget) -> BTreeMap<PathBuf, Vec<u8>> {
    let name = format!("local-{}-{}", budget.0, budget.1);
    let dir = run.parent().unwrap();
    if !dir.join(&name).join("outcome.json").exists() {
        ok(&evolve(dir, &name, budget, &[]).output().unwrap());
    }
    results(&dir.join(name))
}

fn assert_same_as_local(run: &Path, budget: Budget) {
    let here = results(run);
    let there = &local(run, budget);
    // Every candidate's result, to say why one is missing.
    let statuses: Vec<String> = candidates(run)
        .iter()
        .map(|c| match std::fs::read_to_string(c.join("result.json")) {
            Ok(text) => {
                let r: Value = serde_json::from_str(&text).unwrap();
                format!("{}: {} {}", c.display(), r["status"], r["error"])
            }
            Err(e) => format!("{}: no result.json ({e})", c.display()),
        })
        .collect();
    assert_eq!(
        here.keys().collect::<Vec<_>>(),
        there.keys().collect::<Vec<_>>(),
        "{}\n{}",
        run.display(),
        statuses.join("\n")
    );
    // Every candidate trained: an actor and its evaluation each, beside the
    // final actor and the outcome.
    assert_eq!(here.len(), 10, "{:?}\n{}", here.keys(), statuses.join("\n"));
    for (path, bytes) in &here {
        assert!(
            *bytes == there[path],
            "{} differs from the local run's",
            run.join(path).display()
        );
    }
}

/// The Ray dashboard's answer to `GET path`.
fn ray_get(path: &str) -> Value {
    let (address, token) = ray();
    let token = std::fs::read_to_string(token).unwrap();
    let mut r = ureq::get(&format!("{address}{path}"))
        .header("Authorization", format!("Bearer {}", token.trim()))
        .call()
        .unwrap();
    serde_json::from_slice(&r.body_mut().read_to_vec().unwrap()).unwrap()
}

fn ray_post(path: &str) {
    let (address, token) = ray();
    let token = std::fs::read_to_string(token).unwrap();
    ureq::post(&format!("{address}{path}"))
        .header("Authorization", format!("Bearer {}", token.trim()))
        .send_empty()
        .unwrap();
}

/// The folders of a small run's candidates, generation by generation.
fn candidates(run: &Path) -> Vec<PathBuf> {
    ["iter-00", "iter-01"]
        .iter()
        .flat_map(|g| ["cand-0", "cand-1"].map(|c| run.join(g).join(c)))
        .collect()
}

/// The cluster names of a finished run's trained candidates' jobs (from
/// the submission id in `cluster.json`, less `corral-` and the attempt).
fn job_ids(run: &Path) -> Vec<String> {
    candidates(run)
        .iter()
        .map(|c| c.join("train/cluster.json"))
        .filter(|w| w.exists())
        .map(|w| {
            let sid = read_json(&w)["job"].as_str().unwrap().to_string();
            let key = sid.strip_prefix("corral-").unwrap();
            key.rsplit_once('-').unwrap().0.to_string()
        })
        .collect()
}

/// The attempt numbers of Ray's jobs named `id`.
fn attempts(id: &str) -> Vec<String> {
    let jobs = ray_get("/api/jobs/");
    let mut out: Vec<String> = jobs
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|j| j["submission_id"].as_str())
        .filter(|s| s.starts_with(&format!("corral-{id}-")))
        .map(|s| s.rsplit('-').next().unwrap().to_string())
        .collect();
    out.sort();
    out
}

/// Waits until `find` finds something, asking every 200 ms, failing after
/// `limit`.
fn wait_for<T>(limit: Duration, what: &str, mut find: impl FnMut() -> Option<T>) -> T {
    let start = Instant::now();
    loop {
        if let Some(t) = find() {
            return t;
        }
        assert!(start.elapsed() < limit, "no {what} after {limit:?}");
        std::thread::sleep(Duration::from_millis(200));
    }
}

/// `run`'s job that is held at `hold` (a `train` hold: the start of the
/// first training a job reaches), as its Ray submission id: the job of
/// the held candidate (`train/LABEL`), running while it is held.
fn held_ray_job(run: &Path, hold: &Hold) -> String {
    let label = held_label(hold);
    let run = format!("{}/", run.display());
    wait_for(Duration::from_secs(60), "held Ray job", || {
        let jobs = ray_get("/api/jobs/");
        jobs.as_array().unwrap().iter().find_map(|j| {
            let m = &j["metadata"];
            let dir = m["corral_dir"].as_str().unwrap_or_default();
            (dir.starts_with(&run)
                && m["corral_label"] == label.as_str()
                && j["status"] == "RUNNING")
                .then(|| j["submission_id"].as_str().unwrap().to_string())
        })
    })
}

/// The Slurm task (and job folder) of `spool` held at `hold`, once the
/// queue shows it running.
fn held_slurm_task(spool: &Path, hold: &Hold) -> (String, PathBuf) {
    let label = held_label(hold);
    wait_for(Duration::from_secs(60), "held Slurm task", || {
        let q = Command::new("squeue")
            .args(["-h", "-r", "-t", "R", "-o", "%i"])
            .env("SLURM_CONF", slurm())
            .output()
            .unwrap();
        let running: Vec<String> = String::from_utf8_lossy(&q.stdout)
            .lines()
            .map(|l| l.trim().to_string())
            .collect();
        // Folders the coordinator is still filling are looked at again.
        std::fs::read_dir(spool.join("jobs")).ok()?.find_map(|e| {
            let d = e.ok()?.path();
            let spec: Value =
                serde_json::from_str(&std::fs::read_to_string(d.join("job.json")).ok()?).ok()?;
            let task = std::fs::read_to_string(d.join("task")).ok()?;
            let task = task.split_whitespace().next()?.to_string();
            (spec["label"] == label.as_str() && running.contains(&task)).then_some((task, d))
        })
    })
}

/// The label of the candidate whose training is held at `hold`.
fn held_label(hold: &Hold) -> String {
    let point = hold.reached(None, Duration::from_secs(300)).unwrap();
    point
        .strip_prefix("train/")
        .unwrap_or_else(|| panic!("held at {point}"))
        .to_string()
}

/// Job folders every submission of `spool` listed, counted per folder.
fn slurm_submissions(spool: &Path) -> BTreeMap<String, usize> {
    let mut n = BTreeMap::new();
    for e in std::fs::read_dir(spool.join("arrays")).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "list") {
            for line in std::fs::read_to_string(&p).unwrap().lines() {
                *n.entry(line.to_string()).or_default() += 1;
            }
        }
    }
    n
}

fn spawn(mut c: Command) -> Child {
    c.stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

#[test]
fn a_run_on_ray_leaves_the_bytes_of_the_local_run() {
    let dir = scratch("ray");
    // Results through the jobs' logs, and through a shared directory.
    ok(&evolve(&dir, "logs", small(0), &flags(&ray_flags()))
        .output()
        .unwrap());
    assert_same_as_local(&dir.join("logs"), small(0));
    // The same run again, its jobs equal to the first's: submitted anew,
    // not adopted (the run's id tells them apart).
    let shared = dir.join("shared");
    let mut f = ray_flags();
    f.extend(["--shared-dir".into(), shared.display().to_string()]);
    ok(&evolve(&dir, "shared", small(0), &flags(&f))
        .output()
        .unwrap());
    assert_same_as_local(&dir.join("shared"), small(0));
    for run in ["logs", "shared"] {
        for c in candidates(&dir.join(run)) {
            let record = read_json(&c.join("train/cluster.json"));
            assert_eq!(record["adopted"], false, "{}: {record}", c.display());
        }
    }

    let m = read_json(&dir.join("logs/manifest.json"));
    assert_eq!(m["config"]["executor"]["kind"], "ray", "{m}");
    assert_eq!(m["config"]["executor"]["address"], ray().0.as_str());
    // The whole training directory came back, the worker's record with it.
    let train = dir.join("logs/iter-00/cand-0/train");
    for f in [
        "manifest.json",
        "episodes.jsonl",
        "progress.jsonl",
        "reward.rhai",
        "worker.json",
    ] {
        assert!(train.join(f).exists(), "{} has no {f}", train.display());
    }
    assert_eq!(read_json(&train.join("worker.json"))["threads"], 1);
    // One submission per candidate, no more.
    for id in job_ids(&dir.join("logs")) {
        assert_eq!(attempts(&id), ["1"]);
    }
}

#[test]
fn a_run_on_slurm_leaves_the_bytes_of_the_local_run() {
    let dir = scratch("slurm");
    let spool = dir.join("spool");
    ok(&evolve(&dir, "run", small(2), &flags(&slurm_flags(&spool)))
        .output()
        .unwrap());
    assert_same_as_local(&dir.join("run"), small(2));
    let m = read_json(&dir.join("run/manifest.json"));
    assert_eq!(m["config"]["executor"]["kind"], "slurm", "{m}");
    // Each generation one array; each job listed once.
    let subs = slurm_submissions(&spool);
    assert_eq!(subs.len(), 4, "{subs:?}");
    assert!(subs.values().all(|&n| n == 1), "{subs:?}");
    let arrays = std::fs::read_dir(spool.join("arrays"))
        .unwrap()
        .filter(|e| {
            e.as_ref()
                .unwrap()
                .path()
                .extension()
                .is_some_and(|x| x == "sh")
        })
        .count();
    assert_eq!(arrays, 2);
}

/// A program that passes every check (they play unit-length commands
/// only) but throws in training, where commands are shorter.
const THROWS_IN_TRAINING: &str = "```rhai\n\
    // Pays for closing in; throws on a command shorter than half a unit.\n\
    fn reward(s) {\n    if length(s.action(0)) < 0.5 { throw \"a short command\"; }\n    \
    #{ distance: s.closings(0) }\n}\n```";

const GOOD: &str = "```rhai\n// Closing, and a bonus for the capture.\n\
    fn reward(s) { #{ distance: s.closings(0), capture: 10.0 * s.captures_now } }\n```";

#[test]
fn a_worker_that_fails_costs_its_candidate_not_the_run() {
    let dir = scratch("failing");
    for (name, executor) in [
        ("ray", ray_flags()),
        ("slurm", slurm_flags(&dir.join("spool"))),
    ] {
        let server = Server::start(vec![
            Reply::ok(THROWS_IN_TRAINING, 100, 50),
            Reply::ok(GOOD, 100, 50),
        ]);
        let mut args = vec![
            "--designer",
            "llm",
            "--llm-url",
            &server.base_url,
            "--llm-key-env",
            "CORRAL_TEST_CLUSTER_KEY_NEVER_SET",
            "--generations",
            "1",
            "--review",
            "off",
        ];
        args.extend(flags(&executor));
        ok(&evolve(&dir, name, small(3), &args).output().unwrap());
        let failed = read_json(&dir.join(name).join("iter-00/cand-0/result.json"));
        assert_eq!(failed["status"], "failed", "{name}: {failed}");
        let error = failed["error"].as_str().unwrap();
        assert!(
            error.contains("exited with code 1") && error.contains("a short command"),
            "{name}: {error}"
        );
        let trained = read_json(&dir.join(name).join("iter-00/cand-1/result.json"));
        assert_eq!(trained["status"], "trained", "{name}: {trained}");
    }
}

#[test]
fn a_job_cut_short_is_submitted_again() {
    let dir = scratch("cut");
    let budget = small(6);
    // Ray: a job stopped while it runs (held at the start of its training)
    // comes back through a second attempt, which is not held.
    let run = dir.join("ray");
    let hold = Hold::new(&dir.join("hold-ray"), "train");
    let child = spawn(hold.on(evolve(&dir, "ray", budget, &flags(&ray_flags()))));
    let sid = held_ray_job(&run, &hold);
    ray_post(&format!("/api/jobs/{sid}/stop"));
    let end = wait_for(Duration::from_secs(60), "end of the stopped job", || {
        let s = ray_get(&format!("/api/jobs/{sid}"))["status"].clone();
        ["SUCCEEDED", "FAILED", "STOPPED"]
            .contains(&s.as_str().unwrap_or_default())
            .then_some(s)
    });
    assert_eq!(end, "STOPPED");
    ok(&child.wait_with_output().unwrap());
    assert_same_as_local(&run, budget);
    let key = sid.trim_start_matches("corral-").trim_end_matches("-1");
    let again = ray_get(&format!("/api/jobs/corral-{key}-2"));
    assert_eq!(again["status"], "SUCCEEDED", "{again}");

    // Slurm: a task cancelled while it runs vanishes without an exit code
    // and is submitted again.
    let spool = dir.join("spool");
    let run = dir.join("slurm");
    let hold = Hold::new(&dir.join("hold-slurm"), "train");
    let child = spawn(hold.on(evolve(&dir, "slurm", budget, &flags(&slurm_flags(&spool)))));
    let (task, jdir) = held_slurm_task(&spool, &hold);
    let cancel = Command::new("scancel")
        .arg(&task)
        .env("SLURM_CONF", slurm())
        .status()
        .unwrap();
    assert!(cancel.success());
    ok(&child.wait_with_output().unwrap());
    assert_same_as_local(&run, budget);
    let subs = slurm_submissions(&spool);
    assert_eq!(subs[&jdir.display().to_string()], 2, "{subs:?}");
    assert_eq!(subs.values().sum::<usize>(), 5, "{subs:?}");
}

#[test]
fn a_killed_coordinator_resumes_without_submitting_anything_twice() {
    let dir = scratch("killed");
    let budget = small(7);
    let resume = |run: &Path| {
        let mut c = Command::new(env!("CARGO_BIN_EXE_corral"));
        c.args(["evolve", "--resume"])
            .arg(run)
            .env("SLURM_CONF", slurm())
            .env_remove("RAY_AUTH_TOKEN");
        ok(&c.output().unwrap());
    };
    // The coordinator `child` killed while its job is held at `hold`, the
    // job let go on, and the run resumed with the recorded executor (no
    // flags) to the local run's bytes.
    let kill_and_resume = |mut child: Child, hold: &Hold, run: &Path| {
        child.kill().unwrap();
        child.wait().unwrap();
        hold.release();
        resume(run);
        assert_same_as_local(run, budget);
    };

    // Killed while a job is held at its training's start, which then goes
    // on: the resumed coordinator adopts it.
    let run = dir.join("ray");
    let hold = Hold::new(&dir.join("hold-ray"), "train");
    let child = spawn(hold.on(evolve(&dir, "ray", budget, &flags(&ray_flags()))));
    held_ray_job(&run, &hold);
    kill_and_resume(child, &hold, &run);
    let ids = job_ids(&run);
    assert_eq!(ids.len(), 4);
    for id in ids {
        assert_eq!(attempts(&id), ["1"]);
    }

    let spool = dir.join("spool");
    let run = dir.join("slurm");
    let hold = Hold::new(&dir.join("hold-slurm"), "train");
    let child = spawn(hold.on(evolve(&dir, "slurm", budget, &flags(&slurm_flags(&spool)))));
    held_slurm_task(&spool, &hold);
    kill_and_resume(child, &hold, &run);
    let subs = slurm_submissions(&spool);
    assert_eq!(subs.len(), 4, "{subs:?}");
    assert!(subs.values().all(|&n| n == 1), "{subs:?}");
}

#[test]
fn ctrl_c_stops_the_jobs_in_flight_and_records_no_failure() {
    let dir = scratch("ctrl-c");
    let budget = small(8);
    let interrupt = |child: Child| {
        let pid = child.id().to_string();
        assert!(
            Command::new("kill")
                .args(["-INT", &pid])
                .status()
                .unwrap()
                .success()
        );
        let out = child.wait_with_output().unwrap();
        assert!(!out.status.success());
        let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
        assert!(
            stderr.contains("interrupted") && stderr.contains("--resume"),
            "{stderr}"
        );
    };
    // Nothing was recorded as failed: every result on file is a training.
    let no_failure = |run: &Path| {
        for c in ["cand-0", "cand-1"] {
            let r = run.join("iter-00").join(c).join("result.json");
            if r.exists() {
                assert_eq!(read_json(&r)["status"], "trained", "{}", r.display());
            }
        }
    };

    let run = dir.join("ray");
    let hold = Hold::new(&dir.join("hold-ray"), "train");
    let child = spawn(hold.on(evolve(&dir, "ray", budget, &flags(&ray_flags()))));
    let sid = held_ray_job(&run, &hold);
    interrupt(child);
    wait_for(Duration::from_secs(30), "stopped job", || {
        (ray_get(&format!("/api/jobs/{sid}"))["status"] == "STOPPED").then_some(())
    });
    no_failure(&run);

    let spool = dir.join("spool");
    let run = dir.join("slurm");
    let hold = Hold::new(&dir.join("hold-slurm"), "train");
    let child = spawn(hold.on(evolve(&dir, "slurm", budget, &flags(&slurm_flags(&spool)))));
    let (task, _) = held_slurm_task(&spool, &hold);
    interrupt(child);
    let array = task.split('_').next().unwrap().to_string();
    wait_for(Duration::from_secs(30), "cancelled array", || {
        let q = Command::new("squeue")
            .args(["-h", "-o", "%F"])
            .env("SLURM_CONF", slurm())
            .output()
            .unwrap();
        let queued = String::from_utf8_lossy(&q.stdout).into_owned();
        (!queued.lines().any(|l| l.trim() == array)).then_some(())
    });
    no_failure(&run);
}

/// A file with the ELF header of an aarch64 Linux executable.
fn aarch64_binary(dir: &Path) -> PathBuf {
    let mut header = vec![0u8; 64];
    header[..7].copy_from_slice(&[0x7f, b'E', b'L', b'F', 2, 1, 1]);
    header[16] = 2;
    header[18] = 0xb7;
    let path = dir.join("corral-aarch64");
    std::fs::write(&path, header).unwrap();
    path
}

#[test]
fn a_cluster_that_cannot_be_used_is_an_error_before_any_work() {
    let dir = scratch("refused");
    let address = &ray().0;
    let before_any_work = |name: &str| {
        assert!(
            !dir.join(name).join("manifest.json").exists(),
            "{name} started"
        );
    };
    // Nothing listens there.
    let err = fails(&mut evolve(
        &dir,
        "closed",
        small(5),
        &["--executor", "ray", "--ray-address", "http://127.0.0.1:9"],
    ));
    assert!(
        err.contains("cannot reach the Ray dashboard at http://127.0.0.1:9"),
        "{err}"
    );
    before_any_work("closed");
    // No token, and a wrong one.
    let err = fails(&mut evolve(
        &dir,
        "anonymous",
        small(5),
        &["--executor", "ray", "--ray-address", address],
    ));
    assert!(
        err.contains("refused the token") && err.contains("HTTP 401"),
        "{err}"
    );
    let err = fails(
        evolve(
            &dir,
            "wrong",
            small(5),
            &["--executor", "ray", "--ray-address", address],
        )
        .env("RAY_AUTH_TOKEN", "not-the-token"),
    );
    assert!(
        err.contains("refused the token from RAY_AUTH_TOKEN"),
        "{err}"
    );
    before_any_work("wrong");
    // A worker binary for another platform.
    let foreign = aarch64_binary(&dir);
    let foreign = foreign.display().to_string();
    let mut f = ray_flags();
    f.extend(["--worker-binary".into(), foreign.clone()]);
    let err = fails(&mut evolve(&dir, "foreign", small(5), &flags(&f)));
    assert!(
        err.contains(&foreign) && err.contains("built for aarch64") && err.contains("runs x86_64"),
        "{err}"
    );
    let mut f = slurm_flags(&dir.join("spool"));
    f.extend(["--worker-binary".into(), foreign.clone()]);
    let err = fails(&mut evolve(&dir, "foreign-slurm", small(5), &flags(&f)));
    assert!(err.contains("built for aarch64"), "{err}");
    before_any_work("foreign-slurm");
    // A Slurm controller that does not answer.
    let conf = dir.join("dead-slurm.conf");
    let text = std::fs::read_to_string(slurm()).unwrap();
    std::fs::write(
        &conf,
        text.replace("SlurmctldPort=16817", "SlurmctldPort=9"),
    )
    .unwrap();
    let err = fails(
        evolve(
            &dir,
            "dead",
            small(5),
            &flags(&slurm_flags(&dir.join("spool"))),
        )
        .env("SLURM_CONF", &conf),
    );
    assert!(err.contains("the Slurm cluster does not answer"), "{err}");
    before_any_work("dead");
}

#[test]
fn a_worker_that_leaves_no_result_is_retried_then_reported() {
    // `true` runs in place of corral: every job ends cleanly with nothing.
    let dir = scratch("empty");
    let mut f = ray_flags();
    f.extend(["--worker-binary", "/bin/true", "--retries", "1"].map(String::from));
    let err = fails(&mut evolve(&dir, "ray", small(4), &flags(&f)));
    assert!(err.contains("no candidate could be trained"), "{err}");
    let r = read_json(&dir.join("ray/iter-00/cand-0/result.json"));
    let error = r["error"].as_str().unwrap();
    assert!(
        error.contains("none of 2 attempts") && error.contains("holds no bundle"),
        "{error}"
    );
    let mut f = slurm_flags(&dir.join("spool"));
    f.extend(["--worker-binary", "/bin/true"].map(String::from));
    fails(&mut evolve(&dir, "slurm", small(4), &flags(&f)));
    let r = read_json(&dir.join("slurm/iter-00/cand-0/result.json"));
    let error = r["error"].as_str().unwrap();
    assert!(error.contains("exited cleanly but left no"), "{error}");
}

#[test]
fn an_experiment_on_slurm_leaves_the_tables_of_the_local_one() {
    // Every training of the table (the MAPPO and QMIX rows, every evolving
    // row's candidates) goes through the executor.
    let dir = scratch("experiment");
    let run = |name: &str, extra: &[String]| {
        let mut c = Command::new(env!("CARGO_BIN_EXE_corral"));
        c.args(["experiment", "table1", "--quick", "--trials", "10", "--out"])
            .arg(dir.join(name))
            .args(extra)
            .env("SLURM_CONF", slurm());
        ok(&c.output().unwrap());
        dir.join(name)
    };
    let local = run("local", &[]);
    let spool = dir.join("spool");
    let cluster = run("slurm", &slurm_flags(&spool));
    let (a, b) = (results(&local), results(&cluster));
    assert_eq!(a.keys().collect::<Vec<_>>(), b.keys().collect::<Vec<_>>());
    assert!(a.len() >= 20, "{a:?}");
    for (path, bytes) in &a {
        assert!(
            *bytes == b[path],
            "{} differs",
            cluster.join(path).display()
        );
    }
    let table = |d: &Path| std::fs::read_to_string(d.join("table.csv")).unwrap();
    assert_eq!(table(&local), table(&cluster));
    let m = read_json(&cluster.join("manifest.json"));
    assert_eq!(m["config"]["executor"]["kind"], "slurm", "{m}");
    // Every distinct training the local run made, submitted once: equal
    // specs are one job (the RAG-only row's generation is the full row's
    // first one).
    fn specs(d: &Path, out: &mut std::collections::BTreeSet<String>) -> usize {
        let mut n = 0;
        for p in std::fs::read_dir(d).unwrap().map(|e| e.unwrap().path()) {
            if p.is_dir() {
                n += specs(&p, out);
            } else if p.ends_with("worker.json") {
                out.insert(read_json(&p)["job"].as_str().unwrap().to_string());
                n += 1;
            }
        }
        n
    }
    let mut distinct = std::collections::BTreeSet::new();
    let trainings = specs(&local, &mut distinct);
    assert!(
        trainings >= 20 && distinct.len() < trainings,
        "{trainings} {distinct:?}"
    );
    let subs = slurm_submissions(&spool);
    assert_eq!(subs.len(), distinct.len(), "{subs:?}");
    assert!(subs.values().all(|&n| n == 1), "{subs:?}");
}
