//! The `corral` binary that cluster workers run: this process's own unless
//! another is named, checked against the platform the cluster reports
//! before anything is submitted, and shipped without its debug information
//! (the release build's is nine tenths of its size).

use anyhow::{Context, Result, bail};
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};

/// The worker binary, read and checked.
pub struct WorkerBinary {
    /// Where it was read from.
    pub path: PathBuf,
    /// The bytes to ship (debug information stripped when `strip` is at hand).
    pub bytes: Vec<u8>,
    /// 16 hex digits of their SHA-256: the content address on the cluster.
    pub hash: String,
}

impl WorkerBinary {
    /// `path`, or this process's executable.
    pub fn load(path: Option<&Path>) -> Result<Self> {
        let path = match path {
            Some(p) => p.to_path_buf(),
            None => std::env::current_exe().context("finding the corral binary")?,
        };
        let raw = std::fs::read(&path)
            .with_context(|| format!("reading the worker binary {}", path.display()))?;
        architecture(&raw)
            .map_err(|e| anyhow::anyhow!("the worker binary {}: {e}", path.display()))?;
        let bytes = stripped(&path).unwrap_or(raw);
        let hash = super::bundle::hex(&Sha256::digest(&bytes)[..8]);
        Ok(Self { path, bytes, hash })
    }

    /// Fails, naming both, unless the binary runs on machines whose
    /// `uname -m` is `machine`.
    pub fn check_runs_on(&self, machine: &str, cluster: &str) -> Result<()> {
        let arch = architecture(&self.bytes)?;
        let same = arch == machine
            || (arch == "aarch64" && machine == "arm64")
            || (arch == "arm" && machine.starts_with("arm"));
        if !same {
            bail!(
                "the worker binary {} is built for {arch}, but {cluster} runs {machine}: \
                 build corral for {machine} and pass it with --worker-binary",
                self.path.display()
            );
        }
        Ok(())
    }
}

/// The CPU a Linux (ELF) executable is built for, as `uname -m` names it;
/// an error names what else it is.
pub fn architecture(bytes: &[u8]) -> Result<&'static str> {
    match bytes {
        [0x7f, b'E', b'L', b'F', class, data, ..] if bytes.len() >= 20 => {
            let m = if *data == 1 {
                u16::from_le_bytes([bytes[18], bytes[19]])
            } else {
                u16::from_be_bytes([bytes[18], bytes[19]])
            };
            Ok(match (m, class) {
                (0x3e, _) => "x86_64",
                (0xb7, _) => "aarch64",
                (0x28, _) => "arm",
                (0x03, _) => "i686",
                (0xf3, 2) => "riscv64",
                (0x15, _) => "ppc64le",
                _ => bail!("an ELF file for machine type {m:#x}, which Corral does not know"),
            })
        }
        [0xcf, 0xfa, 0xed, 0xfe, ..] | [0xfe, 0xed, 0xfa, 0xcf, ..] => {
            bail!("a macOS (Mach-O) executable, not a Linux one")
        }
        [b'M', b'Z', ..] => bail!("a Windows executable, not a Linux one"),
        _ => bail!("not an executable (no ELF header)"),
    }
}

/// `path` without debug information, when the `strip` tool is installed.
fn stripped(path: &Path) -> Option<Vec<u8>> {
    let out = std::env::temp_dir().join(format!("corral-stripped-{}", std::process::id()));
    let ok = std::process::Command::new("strip")
        .arg("--strip-debug")
        .arg("-o")
        .arg(&out)
        .arg(path)
        .stderr(std::process::Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    let bytes = ok.then(|| std::fs::read(&out).ok()).flatten();
    let _ = std::fs::remove_file(&out);
    bytes
}

#[cfg(test)]
mod tests {
    use super::*;

    fn elf(machine: u16) -> Vec<u8> {
        let mut h = vec![0u8; 64];
        h[..6].copy_from_slice(&[0x7f, b'E', b'L', b'F', 2, 1]);
        h[18..20].copy_from_slice(&machine.to_le_bytes());
        h
    }

    #[test]
    fn executables_are_told_apart_by_their_headers() {
        assert_eq!(architecture(&elf(0x3e)).unwrap(), "x86_64");
        assert_eq!(architecture(&elf(0xb7)).unwrap(), "aarch64");
        let this = std::fs::read(std::env::current_exe().unwrap()).unwrap();
        assert_eq!(architecture(&this).unwrap(), std::env::consts::ARCH);
        let err = |b: &[u8]| architecture(b).unwrap_err().to_string();
        assert!(err(&elf(0x1234)).contains("0x1234"));
        assert!(err(&[0xcf, 0xfa, 0xed, 0xfe, 7, 0, 0, 1]).contains("macOS"));
        assert!(err(b"MZ\x90\x00").contains("Windows"));
        assert!(err(b"#!/bin/sh\n").contains("no ELF header"));
        assert!(err(&elf(0x3e)[..12]).contains("no ELF header"));
    }

    #[test]
    fn a_binary_for_another_machine_is_refused_by_name() {
        let b = WorkerBinary {
            path: "/opt/corral-arm".into(),
            bytes: elf(0xb7),
            hash: "0".repeat(16),
        };
        assert!(b.check_runs_on("aarch64", "the cluster").is_ok());
        assert!(b.check_runs_on("arm64", "the cluster").is_ok());
        let e = b
            .check_runs_on("x86_64", "the cluster")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("/opt/corral-arm")
                && e.contains("aarch64")
                && e.contains("the cluster runs x86_64"),
            "{e}"
        );
    }
}
