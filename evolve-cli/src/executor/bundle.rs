//! A training directory as bytes and back: a zip archive (stored, so the
//! bytes are the files'), and its base64 text between two marker lines
//! carrying a nonce, as a worker prints it into a cluster job's log. The
//! nonce tells the bundle from anything else in the log, an earlier
//! attempt's output included; a digest on the closing line catches a log
//! that was cut or mangled.

use anyhow::{Context, Result, bail};
use base64::Engine;
use base64::engine::general_purpose::STANDARD;
use sha2::{Digest, Sha256};
use std::io::{Cursor, Read, Write};
use std::path::{Path, PathBuf};
use zip::write::SimpleFileOptions;

const BEGIN: &str = "CORRAL-BUNDLE-BEGIN";
const END: &str = "CORRAL-BUNDLE-END";
/// Base64 characters per log line.
const LINE: usize = 4096;

/// Every file under `dir`, by relative path in sorted order, as a zip.
pub fn pack(dir: &Path) -> Result<Vec<u8>> {
    let mut files = Vec::new();
    walk(dir, dir, &mut files)?;
    files.sort();
    let mut zip = zip::ZipWriter::new(Cursor::new(Vec::new()));
    let options = SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Stored)
        .large_file(true);
    for rel in files {
        let name = rel
            .to_str()
            .with_context(|| format!("{} is not a UTF-8 path", rel.display()))?;
        let bytes =
            std::fs::read(dir.join(&rel)).with_context(|| format!("reading {}", rel.display()))?;
        zip.start_file(name, options)?;
        zip.write_all(&bytes)?;
    }
    Ok(zip.finish()?.into_inner())
}

fn walk(root: &Path, dir: &Path, out: &mut Vec<PathBuf>) -> Result<()> {
    for entry in std::fs::read_dir(dir).with_context(|| format!("reading {}", dir.display()))? {
        let path = entry?.path();
        if path.is_dir() {
            walk(root, &path, out)?;
        } else {
            out.push(path.strip_prefix(root)?.to_path_buf());
        }
    }
    Ok(())
}

/// Unpacks the zip `bytes` into the new directory `dir`: into `dir.partial`
/// first, renamed when every file is out, so `dir` is whole or absent. A
/// name that would land outside `dir` is an error.
pub fn unpack(bytes: &[u8], dir: &Path) -> Result<()> {
    let mut archive =
        zip::ZipArchive::new(Cursor::new(bytes)).context("the bundle is not a zip")?;
    let partial = dir.with_extension("partial");
    clear(&partial)?;
    let written = extract(&mut archive, &partial);
    if written.is_err() {
        // Nothing half-written stays behind.
        let _ = clear(&partial);
    }
    written?;
    clear(dir)?;
    std::fs::rename(&partial, dir)
        .with_context(|| format!("renaming {} to {}", partial.display(), dir.display()))
}

fn extract(archive: &mut zip::ZipArchive<Cursor<&[u8]>>, into: &Path) -> Result<()> {
    std::fs::create_dir_all(into).with_context(|| format!("creating {}", into.display()))?;
    for i in 0..archive.len() {
        let mut file = archive.by_index(i)?;
        let Some(rel) = file.enclosed_name() else {
            bail!(
                "the bundle holds `{}`, a path outside its directory",
                file.name()
            );
        };
        let path = into.join(rel);
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent)
                .with_context(|| format!("creating {}", parent.display()))?;
        }
        let mut content = Vec::new();
        file.read_to_end(&mut content)
            .with_context(|| format!("reading {} from the bundle", file.name()))?;
        std::fs::write(&path, content).with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}

/// Removes what an unfinished earlier attempt left in `dir`.
pub fn clear(dir: &std::path::Path) -> Result<()> {
    if dir.exists() {
        std::fs::remove_dir_all(dir)
            .with_context(|| format!("clearing the unfinished {}", dir.display()))?;
    }
    Ok(())
}

/// Copies the directory `from` to the new directory `to`, whole or not at all.
pub fn copy_dir(from: &Path, to: &Path) -> Result<()> {
    unpack(&pack(from)?, to)
}

/// `bytes` as log lines between markers carrying `nonce`.
#[must_use]
pub fn encode(nonce: &str, bytes: &[u8]) -> String {
    let text = STANDARD.encode(bytes);
    let mut out = format!("\n{BEGIN} {nonce}\n");
    for chunk in text.as_bytes().chunks(LINE) {
        out.push_str(&String::from_utf8_lossy(chunk));
        out.push('\n');
    }
    out.push_str(&format!("{END} {nonce} {}\n", hex(&Sha256::digest(bytes))));
    out
}

/// The last bundle with `nonce` in `log`: `Ok(None)` when there is none,
/// an error when one is there but cut off or corrupt.
pub fn decode(log: &str, nonce: &str) -> Result<Option<Vec<u8>>> {
    let begin = format!("{BEGIN} {nonce}");
    let lines: Vec<&str> = log.lines().collect();
    let Some(start) = lines.iter().rposition(|l| l.trim_end() == begin) else {
        return Ok(None);
    };
    let mut text = String::new();
    let end = format!("{END} {nonce} ");
    for line in &lines[start + 1..] {
        let line = line.trim_end();
        if let Some(digest) = line.strip_prefix(&end) {
            let bytes = STANDARD
                .decode(text.as_bytes())
                .context("the bundle in the log is not base64")?;
            let got = hex(&Sha256::digest(&bytes));
            if got != digest {
                bail!("the bundle in the log is damaged (SHA-256 {got}, its marker says {digest})");
            }
            return Ok(Some(bytes));
        }
        text.push_str(line);
    }
    bail!("the bundle in the log is cut off before its end marker")
}

/// Lower-case hex.
#[must_use]
pub fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_directory_survives_the_log_and_a_damaged_one_is_named() {
        let tmp = tempfile::tempdir().unwrap();
        let src = tmp.path().join("train");
        std::fs::create_dir_all(src.join("sub")).unwrap();
        std::fs::write(src.join("eval.json"), b"{\"success_rate\": 1.0}").unwrap();
        std::fs::write(src.join("sub/actor.crla"), vec![7u8; 10_000]).unwrap();
        let bytes = pack(&src).unwrap();
        let log = format!("noise\n{}more noise\n", encode("n1", &bytes));
        let back = decode(&log, "n1").unwrap().unwrap();
        let dst = tmp.path().join("back");
        unpack(&back, &dst).unwrap();
        assert_eq!(
            std::fs::read(dst.join("sub/actor.crla")).unwrap(),
            vec![7u8; 10_000]
        );
        assert!(decode(&log, "other").unwrap().is_none());
        let cut = &log[..log.find(END).unwrap()];
        assert!(
            decode(cut, "n1")
                .unwrap_err()
                .to_string()
                .contains("cut off")
        );
        let flipped = log.replacen(
            "noise\n\nCORRAL-BUNDLE-BEGIN n1\nU",
            "noise\n\nCORRAL-BUNDLE-BEGIN n1\nV",
            1,
        );
        assert_ne!(flipped, log);
        assert!(
            decode(&flipped, "n1")
                .unwrap_err()
                .to_string()
                .contains("damaged")
        );
    }

    #[test]
    fn a_bundle_that_would_write_outside_its_directory_is_refused() {
        let mut zip = zip::ZipWriter::new(Cursor::new(Vec::new()));
        zip.start_file("../escaped", SimpleFileOptions::default())
            .unwrap();
        zip.write_all(b"x").unwrap();
        let bytes = zip.finish().unwrap().into_inner();
        let tmp = tempfile::tempdir().unwrap();
        let err = unpack(&bytes, &tmp.path().join("in"))
            .unwrap_err()
            .to_string();
        assert!(err.contains("../escaped"), "{err}");
        assert!(!tmp.path().join("escaped").exists());
        assert!(!tmp.path().join("in").exists());
        assert!(!tmp.path().join("in.partial").exists());
        let err = unpack(b"not a zip", &tmp.path().join("in")).unwrap_err();
        assert!(err.to_string().contains("not a zip"));
    }
}
