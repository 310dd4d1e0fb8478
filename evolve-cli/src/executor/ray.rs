//! Jobs on a Ray cluster through the dashboard's Job Submission REST API
//! (`/api/jobs/`, `/api/packages/`), with the HTTP client the designer
//! uses. The worker binary goes up once as a content-addressed
//! working-directory package; each job runs `corral worker` with its spec
//! in an environment variable and prints its training directory as a
//! bundle into its log (or writes it to a shared directory).
//!
//! Submission ids are `corral-{spec id}-{binary}-{run id}-{attempt}`
//! ([`job::cluster_key`]): a process that finds a job under the id it would
//! submit (an earlier process's of the same run, still running or done)
//! adopts it, so a resumed run submits nothing twice, and no run adopts
//! another's job however long the head keeps it. Corral keeps at
//! most `max_in_flight` jobs submitted, since Ray fails jobs left pending
//! too long.

use super::binary::WorkerBinary;
use super::interrupt::{self, Interrupted};
use super::job::{self, Executor, Job, OnDone};
use super::{bundle, worker};
use crate::run_dir::job::{ClusterRecord, ExecutorSettings, RaySettings};
use crate::run_dir::write_json;
use crate::train::{Bars, TrainOutcome};
use anyhow::{Context, Result, bail};
use serde_json::{Value, json};
use std::hash::{BuildHasher, RandomState};
use std::io::Write;
use std::path::PathBuf;
use std::sync::{Condvar, Mutex};
use std::time::{Duration, Instant};

/// The environment variable a job's spec travels in.
const SPEC_VAR: &str = "CORRAL_JOB";
/// How often a job's status is asked.
const POLL: Duration = Duration::from_millis(500);
/// Largest job log read (a bundle is in it).
const LOG_LIMIT: u64 = 1 << 30;

/// A connected Ray cluster.
pub struct Ray {
    settings: RaySettings,
    http: Http,
    /// `gcs://_ray_pkg_{hash}.zip`: the worker binary.
    package: String,
    /// The worker binary (its bytes are on the cluster).
    binary: WorkerBinary,
    /// Jobs in flight, and the condition to wait for a free slot.
    slots: (Mutex<usize>, Condvar),
}

/// A job's state as Ray reports it.
struct Status {
    state: String,
    exit_code: Option<i64>,
    message: String,
    /// The bundle's nonce, from the job's metadata.
    nonce: Option<String>,
    /// The shared directory the job writes to, if it was given one.
    shared: Option<String>,
}

impl Status {
    fn finished(&self) -> bool {
        matches!(self.state.as_str(), "SUCCEEDED" | "FAILED" | "STOPPED")
    }
}

impl Ray {
    /// Reaches the dashboard, proves the token, checks that the worker
    /// binary runs on the cluster's platform and uploads it if it is not
    /// there yet: every way this can fail is an error before any work.
    pub fn connect(settings: RaySettings) -> Result<Self> {
        anyhow::ensure!(settings.cpus_per_job >= 1, "--ray-cpus must be at least 1");
        anyhow::ensure!(
            settings.max_in_flight >= 1,
            "--max-in-flight must be at least 1"
        );
        let (token, from) = match std::env::var("RAY_AUTH_TOKEN") {
            Ok(t) if !t.is_empty() => (Some(t), "RAY_AUTH_TOKEN".to_string()),
            _ => match &settings.token_file {
                Some(f) => {
                    let t = std::fs::read_to_string(f)
                        .with_context(|| format!("reading the Ray token file {}", f.display()))?;
                    (Some(t.trim().to_string()), f.display().to_string())
                }
                None => (
                    None,
                    "nowhere (no RAY_AUTH_TOKEN, no --ray-token-file)".into(),
                ),
            },
        };
        let http = Http::new(&settings.address, token);
        let (status, body) = http
            .get("/api/version")
            .with_context(|| format!("cannot reach the Ray dashboard at {}", settings.address))?;
        match status {
            200 => {}
            401 | 403 => bail!(
                "the Ray cluster at {} refused the token from {from} (HTTP {status}): \
                 set RAY_AUTH_TOKEN or --ray-token-file to the cluster's token",
                settings.address
            ),
            _ => bail!(
                "{} answered HTTP {status} to /api/version, not as a Ray dashboard does: {}",
                settings.address,
                excerpt(&body)
            ),
        }
        let binary = WorkerBinary::load(settings.worker_binary.as_deref())?;
        let mut ray = Self {
            http,
            package: String::new(),
            binary,
            slots: (Mutex::new(0), Condvar::new()),
            settings,
        };
        let machine = ray.probe_machine()?;
        let cluster = format!("the Ray cluster at {}", ray.settings.address);
        ray.binary.check_runs_on(&machine, &cluster)?;
        ray.package = ray.upload()?;
        // The bytes are on the cluster now.
        ray.binary.bytes = Vec::new();
        interrupt::arm()?;
        Ok(ray)
    }

    /// `uname -m` on a node, through a job of its own.
    fn probe_machine(&self) -> Result<String> {
        let id = format!(
            "corral-probe-{:016x}",
            RandomState::new().hash_one(Instant::now())
        );
        // Ray adds lines of its own to the log: the answer is marked.
        self.submit(
            &json!({ "entrypoint": "echo corral-machine $(uname -m)", "submission_id": id }),
        )?;
        let status = self.wait(&id)?;
        let log = self.logs(&id)?;
        if status.state != "SUCCEEDED" {
            bail!(
                "the Ray cluster at {} could not run a probe job (`uname -m`): {} {}",
                self.settings.address,
                status.state,
                status.message
            );
        }
        log.lines()
            .find_map(|l| l.trim().strip_prefix("corral-machine "))
            .map(str::to_string)
            .with_context(|| format!("the probe job's log does not say the machine: {log}"))
    }

    /// The binary as a working-directory package, uploaded unless the
    /// cluster has it already.
    fn upload(&self) -> Result<String> {
        let binary = &self.binary;
        let name = format!("_ray_pkg_corral_{}.zip", binary.hash);
        let path = format!("/api/packages/gcs/{name}");
        let (status, _) = self.http.get(&path)?;
        if status == 404 {
            let mut zip = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
            let options = zip::write::SimpleFileOptions::default()
                .compression_method(zip::CompressionMethod::Stored)
                .unix_permissions(0o755)
                .large_file(true);
            zip.start_file("corral", options)?;
            zip.write_all(&binary.bytes)?;
            let bytes = zip.finish()?.into_inner();
            let (status, body) = self.http.put(&path, &bytes)?;
            if status != 200 {
                bail!(
                    "uploading the worker binary to {}: HTTP {status} {}",
                    self.settings.address,
                    excerpt(&body)
                );
            }
        } else if status != 200 {
            bail!("asking {} for {name}: HTTP {status}", self.settings.address);
        }
        Ok(format!("gcs://{name}"))
    }

    /// Submits `body`; `false` when a job with its id appeared meanwhile
    /// (another thread or process submitted the same job), to be adopted.
    fn submit(&self, body: &Value) -> Result<bool> {
        let (status, reply) = self.http.post("/api/jobs/", &serde_json::to_vec(body)?)?;
        if status != 200 {
            let sid = body["submission_id"].as_str().unwrap_or_default();
            if self.status(sid)?.is_some() {
                return Ok(false);
            }
            bail!(
                "Ray refused the job {sid}: HTTP {status} {}",
                excerpt(&reply)
            );
        }
        Ok(true)
    }

    /// The job's status, `None` when Ray has no job under `id`.
    fn status(&self, id: &str) -> Result<Option<Status>> {
        let (code, body) = self.http.get(&format!("/api/jobs/{id}"))?;
        if code == 404 {
            return Ok(None);
        }
        if code != 200 {
            bail!("asking Ray for job {id}: HTTP {code} {}", excerpt(&body));
        }
        let v: Value = serde_json::from_slice(&body)
            .with_context(|| format!("Ray's answer about job {id} is not JSON"))?;
        Ok(Some(Status {
            state: v["status"].as_str().unwrap_or("UNKNOWN").to_string(),
            exit_code: v["driver_exit_code"].as_i64(),
            message: v["message"].as_str().unwrap_or_default().to_string(),
            nonce: v["metadata"]["corral_nonce"].as_str().map(str::to_string),
            shared: v["metadata"]["corral_shared"].as_str().map(str::to_string),
        }))
    }

    /// Polls until `id` finishes; on Ctrl-C stops it and fails. The
    /// dashboard may drop a request now and then: only 20 failures in a row
    /// (10 s) end the wait, as an interruption of the run.
    fn wait(&self, id: &str) -> Result<Status> {
        let mut failures = 0;
        loop {
            if interrupt::requested() {
                self.stop(id);
                return Err(Interrupted(format!("Ray job {id} was stopped")).into());
            }
            match self.status(id) {
                Ok(Some(s)) if s.finished() => return Ok(s),
                Ok(Some(_)) => failures = 0,
                Ok(None) => {
                    return Ok(Status {
                        state: "VANISHED".into(),
                        exit_code: None,
                        message: "Ray no longer knows the job".into(),
                        nonce: None,
                        shared: None,
                    });
                }
                Err(e) => {
                    failures += 1;
                    if failures >= 20 {
                        // The cluster, not the job: stop the run, record no
                        // failure, resume later.
                        let why =
                            format!("the Ray dashboard stopped answering about job {id}: {e:#}");
                        return Err(Interrupted(why).into());
                    }
                }
            }
            std::thread::sleep(POLL);
        }
    }

    fn stop(&self, id: &str) {
        let _ = self.http.post(&format!("/api/jobs/{id}/stop"), b"");
    }

    fn logs(&self, id: &str) -> Result<String> {
        let (code, body) = self.http.get(&format!("/api/jobs/{id}/logs"))?;
        if code != 200 {
            bail!("reading the log of Ray job {id}: HTTP {code}");
        }
        let v: Value = serde_json::from_slice(&body)
            .with_context(|| format!("the log of Ray job {id} is not JSON"))?;
        Ok(v["logs"].as_str().unwrap_or_default().to_string())
    }

    fn acquire(&self) {
        let (count, free) = &self.slots;
        let mut n = count.lock().unwrap_or_else(|e| e.into_inner());
        while *n >= self.settings.max_in_flight {
            n = free.wait(n).unwrap_or_else(|e| e.into_inner());
        }
        *n += 1;
    }

    fn release(&self) {
        let (count, free) = &self.slots;
        *count.lock().unwrap_or_else(|e| e.into_inner()) -= 1;
        free.notify_one();
    }

    /// One job, through as many attempts as it takes.
    fn run_one(&self, job: &Job) -> Result<TrainOutcome> {
        let id = job::cluster_key(job, &self.binary, self.settings.run_id.as_deref())?;
        let mut reasons = Vec::new();
        for attempt in 1..=self.settings.retries + 1 {
            let sid = format!("corral-{id}-{attempt}");
            let found = self.status(&sid)?;
            // A job that failed or vanished under this id is history: the
            // next attempt has an id of its own.
            if let Some(s) = &found
                && s.finished()
                && s.state != "SUCCEEDED"
            {
                if let Some(e) = self.worker_failed(&sid, s)? {
                    return Err(e);
                }
                reasons.push(format!("{sid}: {} {}", s.state, s.message));
                continue;
            }
            self.acquire();
            if interrupt::requested() {
                self.release();
                return Err(Interrupted(format!("{} was not submitted", job.spec.label)).into());
            }
            let since = Instant::now();
            let adopted = found.is_some();
            let result = self.attempt(job, &sid, found).and_then(|r| {
                if r.is_ok() {
                    let record = ClusterRecord {
                        executor: "ray".into(),
                        job: sid.clone(),
                        attempt,
                        adopted,
                        seconds: since.elapsed().as_secs_f64(),
                    };
                    write_json(&ClusterRecord::path(&job.dir), &record)?;
                }
                Ok(r)
            });
            self.release();
            match result? {
                Ok(outcome) => return Ok(outcome),
                Err(reason) => reasons.push(reason),
            }
        }
        bail!(
            "{} came back from none of {} attempts on Ray: {}",
            job.spec.label,
            self.settings.retries + 1,
            reasons.join("; ")
        )
    }

    /// Submits `sid` (unless `found` is it, adopted), waits and collects.
    /// The inner error is a reason to try again; the outer one is final.
    fn attempt(
        &self,
        job: &Job,
        sid: &str,
        found: Option<Status>,
    ) -> Result<std::result::Result<TrainOutcome, String>> {
        // How the job hands its directory back, as it was submitted: an
        // adopted job keeps the way it was given.
        let (nonce, shared) = match &found {
            Some(s) => match (&s.nonce, &s.shared) {
                (Some(n), shared) => (n.clone(), shared.clone().map(PathBuf::from)),
                (None, _) => bail!("Ray job {sid} was not submitted by Corral"),
            },
            None => {
                let nonce = format!(
                    "{:016x}",
                    RandomState::new().hash_one((sid, Instant::now()))
                );
                let shared = self.settings.shared_dir.as_ref().map(|d| d.join(sid));
                let out = match &shared {
                    Some(d) => format!(
                        "--out {}",
                        worker::shell_quote(&d.join("train").to_string_lossy())
                    ),
                    None => format!("--bundle {nonce}"),
                };
                let mut metadata = json!({
                    "corral_nonce": nonce,
                    "corral_label": job.spec.label,
                    "corral_dir": job.dir.display().to_string(),
                });
                if let Some(d) = &shared {
                    metadata["corral_shared"] = json!(d.display().to_string());
                }
                // A fault test's hold reaches the worker as it would locally.
                let mut env_vars = json!({ SPEC_VAR: job.spec.to_json()? });
                for (k, v) in crate::hold::forwarded() {
                    env_vars[k] = json!(v);
                }
                let submitted = self.submit(&json!({
                    "entrypoint": format!("chmod +x corral && exec ./corral worker --job-env {SPEC_VAR} {out}"),
                    "submission_id": sid,
                    "entrypoint_num_cpus": self.settings.cpus_per_job,
                    "runtime_env": {
                        "working_dir": self.package,
                        "env_vars": env_vars,
                    },
                    "metadata": metadata,
                }))?;
                if !submitted {
                    return self.attempt(job, sid, self.status(sid)?);
                }
                (nonce, shared)
            }
        };
        let status = self.wait(sid)?;
        if let Some(e) = self.worker_failed(sid, &status)? {
            return Err(e);
        }
        if status.state != "SUCCEEDED" {
            return Ok(Err(format!("{sid}: {} {}", status.state, status.message)));
        }
        bundle::clear(&job.dir)?;
        match shared {
            Some(d) => {
                let from = d.join("train");
                if !from.join(worker::RECORD).exists() {
                    return Ok(Err(format!("{sid}: nothing in {}", from.display())));
                }
                bundle::copy_dir(&from, &job.dir)?;
                std::fs::remove_dir_all(&d).with_context(|| format!("removing {}", d.display()))?;
            }
            None => match bundle::decode(&self.logs(sid)?, &nonce) {
                Ok(Some(bytes)) => bundle::unpack(&bytes, &job.dir)?,
                Ok(None) => return Ok(Err(format!("{sid}: its log holds no bundle"))),
                Err(e) => return Ok(Err(format!("{sid}: {e}"))),
            },
        }
        Ok(Ok(job::outcome(job)?))
    }

    /// The worker's own failure (it ran and exited non-zero): final, with
    /// the end of its log.
    fn worker_failed(&self, sid: &str, s: &Status) -> Result<Option<anyhow::Error>> {
        if s.state != "FAILED" || s.exit_code.is_none_or(|c| c == 0) {
            return Ok(None);
        }
        let log = self.logs(sid).unwrap_or_default();
        Ok(Some(anyhow::anyhow!(
            "the worker of Ray job {sid} exited with code {}:\n{}",
            s.exit_code.unwrap_or_default(),
            worker::tail(&log)
        )))
    }
}

impl Executor for Ray {
    fn settings(&self) -> ExecutorSettings {
        ExecutorSettings::Ray(self.settings.clone())
    }

    fn threads_per_job(&self) -> usize {
        self.settings.cpus_per_job
    }

    fn run(&self, jobs: &[Job], _bars: Bars<'_>, done: &OnDone<'_>) {
        std::thread::scope(|s| {
            for (k, job) in jobs.iter().enumerate() {
                s.spawn(move || done(k, self.run_one(job)));
            }
            // On Ctrl-C, the jobs in flight are stopped by their waiters.
        });
    }
}

/// The dashboard's HTTP API, with the token on every request.
struct Http {
    agent: ureq::Agent,
    base: String,
    token: Option<String>,
}

impl Http {
    fn new(address: &str, token: Option<String>) -> Self {
        let agent = ureq::Agent::config_builder()
            .timeout_global(Some(Duration::from_secs(120)))
            .http_status_as_error(false)
            .build()
            .into();
        Self {
            agent,
            base: address.trim_end_matches('/').to_string(),
            token,
        }
    }

    fn auth<B>(&self, r: ureq::RequestBuilder<B>) -> ureq::RequestBuilder<B> {
        match &self.token {
            Some(t) => r.header("Authorization", format!("Bearer {t}")),
            None => r,
        }
    }

    /// The status and body of the answer to `method url` (`sent`, as the
    /// agent sent it), no longer than [`LOG_LIMIT`].
    fn answer(
        &self,
        method: &str,
        url: &str,
        sent: Result<ureq::http::Response<ureq::Body>, ureq::Error>,
    ) -> Result<(u16, Vec<u8>)> {
        let mut r = sent.with_context(|| format!("{method} {url}"))?;
        let status = r.status().as_u16();
        let body = r.body_mut().with_config().limit(LOG_LIMIT).read_to_vec()?;
        Ok((status, body))
    }

    fn get(&self, path: &str) -> Result<(u16, Vec<u8>)> {
        let url = format!("{}{path}", self.base);
        self.answer("GET", &url, self.auth(self.agent.get(&url)).call())
    }

    fn post(&self, path: &str, body: &[u8]) -> Result<(u16, Vec<u8>)> {
        let url = format!("{}{path}", self.base);
        let r = self.auth(self.agent.post(&url));
        self.answer(
            "POST",
            &url,
            r.header("Content-Type", "application/json").send(body),
        )
    }

    fn put(&self, path: &str, body: &[u8]) -> Result<(u16, Vec<u8>)> {
        let url = format!("{}{path}", self.base);
        self.answer("PUT", &url, self.auth(self.agent.put(&url)).send(body))
    }
}

fn excerpt(body: &[u8]) -> String {
    let text = String::from_utf8_lossy(body);
    text.chars().take(300).collect()
}
