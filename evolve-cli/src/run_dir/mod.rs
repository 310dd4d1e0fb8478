//! Every file a run leaves, by path and by type: the one place that names a
//! run directory's files and says what each holds. A stage writes a record
//! through the type here and every later stage (analyzer, evolution, report,
//! experiments) reads it back through the same type.
//!
//! `train` is a training run (`corral train`, an evolution candidate, an
//! experiment unit); `evolve` is an evolution run and its candidates;
//! `experiment` is a table's units. Files are written atomically (a
//! temporary file, then a rename), so a killed process leaves either the old
//! file or the new one.

/// A directory of a run, by type: `new` wraps a path, `path` gives it back,
/// and the type's own methods name the files in it.
macro_rules! directory {
    ($(#[$doc:meta])* $name:ident) => {
        $(#[$doc])*
        #[derive(Clone, Debug, PartialEq, Eq)]
        pub struct $name(std::path::PathBuf);

        impl $name {
            /// The directory at `dir`.
            #[must_use]
            pub fn new(dir: impl Into<std::path::PathBuf>) -> Self {
                Self(dir.into())
            }

            /// The directory itself.
            #[must_use]
            pub fn path(&self) -> &std::path::Path {
                &self.0
            }
        }
    };
}

pub mod evolve;
pub mod experiment;
pub mod job;
pub mod train;

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Writes `bytes` to `path` atomically (temporary file, then rename): a
/// reader finds the old file or the new one, never part of one. A failed
/// write (a full or read-only disk) removes its temporary file and names
/// the file it was for.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, bytes)
        .and_then(|()| std::fs::rename(&tmp, path))
        .inspect_err(|_| {
            let _ = std::fs::remove_file(&tmp);
        })
        .with_context(|| format!("writing {} ({} bytes)", path.display(), bytes.len()))
}

/// Whether `error` comes from a disk that refused a write (full, over quota,
/// read-only, no permission): a fault of the machine, not of the work, so a
/// run stops on it instead of recording the work as failed.
pub fn disk_refused(error: &anyhow::Error) -> bool {
    use std::io::ErrorKind::{PermissionDenied, QuotaExceeded, ReadOnlyFilesystem, StorageFull};
    error.chain().any(|e| {
        e.downcast_ref::<std::io::Error>().is_some_and(|e| {
            matches!(
                e.kind(),
                StorageFull | QuotaExceeded | ReadOnlyFilesystem | PermissionDenied
            )
        })
    })
}

/// `error`, and if a disk refused a write (full, read-only, no permission)
/// what that left and how to go on: `resume` is the command that carries on
/// from what `dir` holds.
pub fn disk_fault(error: anyhow::Error, dir: &Path, resume: &str) -> anyhow::Error {
    if !disk_refused(&error) {
        return error;
    }
    let next = if dir.join("manifest.json").exists() {
        format!(
            "every file written before it is whole and kept; once there is room (or write \
             access), `{resume}` goes on from there"
        )
    } else {
        "the run had not started; once there is room (or write access), start it again".into()
    };
    error.context(format!(
        "the disk refused a write in {}: {next}",
        dir.display()
    ))
}

/// Writes `v` as pretty JSON to `path`, making its folder first.
pub fn write_json(path: &Path, v: &impl Serialize) -> Result<()> {
    if let Some(d) = path.parent() {
        std::fs::create_dir_all(d)?;
    }
    write_atomic(path, serde_json::to_string_pretty(v)?.as_bytes())
}

/// Reads the JSON record at `path`, naming the file when it is missing or
/// does not hold a `T`.
pub fn read_json<T: for<'de> Deserialize<'de>>(path: &Path) -> Result<T> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{} is corrupt", path.display()))
}

/// How a run was made, at the top of every manifest: the command, the
/// commit, the versions and the scenario as played. Fields in alphabetical
/// order, as the manifests have always been written.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Provenance {
    /// The command line.
    pub command: Vec<String>,
    /// The commit of the binary's source ([`commit`]).
    pub commit: String,
    /// Corral's version.
    pub corral_version: String,
    /// The compiler that built the binary.
    pub rustc: String,
    /// The scenario's name.
    pub scenario_name: String,
    /// The scenario file as played.
    pub scenario_toml: String,
    /// The CPU architecture.
    pub target: String,
}

impl Provenance {
    /// This process's provenance for a run of `scenario`.
    pub fn of(scenario: &corral_trainer::scenario_file::NamedScenario) -> anyhow::Result<Self> {
        Ok(Self {
            command: std::env::args().collect(),
            commit: commit(),
            corral_version: env!("CARGO_PKG_VERSION").into(),
            rustc: env!("CORRAL_RUSTC_VERSION").into(),
            scenario_name: scenario.name.clone(),
            scenario_toml: scenario.to_toml()?,
            target: std::env::consts::ARCH.into(),
        })
    }
}

/// The git commit of the source tree the binary was built from, with
/// `-dirty` when its source differed from it; `unknown` outside a checkout
/// (taken at build time, `build.rs`).
pub fn commit() -> String {
    env!("CORRAL_COMMIT").into()
}
