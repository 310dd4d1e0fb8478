//! `corral experiment --quick`: the whole pipeline of the paper's tables on
//! tiny budgets. The figures mean nothing at this size; what is checked is
//! that every cell of every row was really computed, and resumes.

mod common;

use common::bin::{corral_fails, corral_ok, corral_ok_cached, fails, json, succeeds, temp_dir};

use std::path::{Path, PathBuf};
use std::process::Command;

/// `table.csv` as rows of (scenario-evader, method) -> fields.
fn csv(dir: &Path) -> Vec<Vec<String>> {
    std::fs::read_to_string(dir.join("table.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(String::from).collect())
        .collect()
}

/// The rows every table ends with: the teacher, its distilled student
/// (learned) and the reference.
const TAUGHT: [&str; 3] = ["teacher", "student", "reference"];

/// `corral experiment --resume dir` with `extra` flags, which must succeed:
/// what it logged.
fn resume(dir: &Path, extra: &[&str]) -> String {
    let out = corral_ok(&[&["experiment", "--resume", dir.to_str().unwrap()], extra].concat());
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// The same, which must fail: what it said.
fn resume_fails(dir: &Path, extra: &[&str]) -> String {
    corral_fails(&[&["experiment", "--resume", dir.to_str().unwrap()], extra].concat())
}

/// Checks every cell of the table in `dir`: the rows `methods` and then
/// [`TAUGHT`], those of `learning` and the student really trained.
fn check_table(dir: &Path, cells: &[(&str, &str)], methods: &[&str], learning: &[&str]) {
    let methods = &[methods, &TAUGHT[..]].concat();
    let learning = &[learning, &["student"][..]].concat();
    let rows = csv(dir);
    assert_eq!(rows.len(), cells.len() * methods.len(), "{rows:?}");
    for (sc, ev) in cells {
        for m in methods {
            let row = rows
                .iter()
                .find(|r| r[1] == *sc && r[2] == *ev && r[3] == *m)
                .unwrap_or_else(|| panic!("no row for {sc} {ev} {m}"));
            assert_eq!(row[4], "1", "{sc} {ev} {m}: seeds");
            let rate: f64 = row[5].parse().unwrap();
            assert!((0.0..=1.0).contains(&rate), "{row:?}");
            let unit = dir.join(format!("units/{sc}-{ev}__{m}__0.json"));
            let u = json(&unit);
            assert_eq!(u["eval"]["trials"], 50, "{}", unit.display());
            if learning.contains(m) {
                // Really trained: its run directory holds the training record.
                let run = PathBuf::from(u["run_dir"].as_str().unwrap());
                let trained = ["episodes.jsonl", "outcome.json", "distill.jsonl"]
                    .iter()
                    .any(|f| run.join(f).exists());
                assert!(
                    trained,
                    "{m} in {sc} {ev} left no training in {}",
                    run.display()
                );
            }
        }
        // The greedy row is the same evaluation `corral eval` makes.
        let out = corral_ok(&[
            "eval",
            "--baseline",
            "greedy",
            "--scenario",
            sc,
            "--evader",
            ev,
            "--trials",
            "50",
            "--json",
        ]);
        let direct: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        let unit = json(&dir.join(format!("units/{sc}-{ev}__greedy__0.json")));
        assert_eq!(
            unit["eval"]["mean_capture_steps"],
            direct["mean_capture_steps"]
        );
        assert_eq!(unit["eval"]["successes"], direct["successes"]);
    }
    // Steps over all trials count a failure as the 50-step limit, and the gap
    // closed is measured on them.
    let num = |r: &Vec<String>, i: usize| -> f64 { r[i].parse().unwrap() };
    for (sc, ev) in cells {
        let row = |m: &str| {
            rows.iter()
                .find(|r| r[1] == *sc && r[2] == *ev && r[3] == m)
                .unwrap()
        };
        let (g, r) = (num(row("greedy"), 11), num(row("reference"), 11));
        for m in methods {
            let x = row(m);
            let rate = num(x, 5);
            let all = if rate > 0.0 {
                rate * num(x, 8) + (1.0 - rate) * 50.0
            } else {
                50.0
            };
            assert!((num(x, 11) - all).abs() < 1e-3, "{x:?}");
            if *m != "greedy" && g - r > 1e-6 {
                let gap = (g - num(x, 11)) / (g - r);
                assert!((num(x, 12) - gap).abs() < 1e-3, "{x:?}");
            }
        }
    }
    let md = std::fs::read_to_string(dir.join("table.md")).unwrap();
    assert!(!md.contains("not run"), "{md}");
    let manifest = json(&dir.join("manifest.json"));
    // The commit of the source the binary was built from (tests run in a checkout).
    let commit = manifest["commit"].as_str().unwrap();
    let head = commit.strip_suffix("-dirty").unwrap_or(commit);
    assert!(
        head.len() == 40 && head.bytes().all(|b| b.is_ascii_hexdigit()),
        "{commit}"
    );
    assert_eq!(manifest["config"]["trials"], 50);
}

/// Every cell of Table I, its learned rows from the cell's teacher (the
/// default): the rows and candidates of a cell and seed share one distilled
/// student, kept once.
#[test]
fn quick_table1_computes_every_cell() {
    let dir = temp_dir("t1");
    let cache = dir.join("cache");
    let table = dir.join("table");
    let args = [
        "experiment",
        "table1",
        "--quick",
        "--out",
        table.to_str().unwrap(),
    ];
    corral_ok_cached(&args, &cache);
    let students = std::fs::read_dir(cache.join("students")).unwrap().count();
    assert_eq!(students, 4, "one student per cell");
    let dir = dir.join("table");
    let cells = [
        ("3v1", "nonlinear"),
        ("3v1", "greedy"),
        ("4v2", "nonlinear"),
        ("4v2", "greedy"),
    ];
    let methods = [
        "greedy",
        "apollonius-maddpg",
        "apollonius-qmix",
        "full",
        "rag-only",
        "evolution-only",
    ];
    check_table(
        &dir,
        &cells,
        &methods,
        &[
            "apollonius-maddpg",
            "apollonius-qmix",
            "full",
            "rag-only",
            "evolution-only",
        ],
    );
    let md = std::fs::read_to_string(dir.join("table.md")).unwrap();
    // The paper's own figures sit beside ours.
    assert!(md.contains("(17.00)") && md.contains("(41.97)"), "{md}");
    // The oracle bound is a lower bound: never above greedy pursuit.
    let rows = csv(&dir);
    for sc in ["3v1", "4v2"] {
        let steps = |m: &str| -> f64 {
            let r = rows
                .iter()
                .find(|r| r[1] == sc && r[2] == "nonlinear" && r[3] == m)
                .unwrap();
            r[8].parse().unwrap()
        };
        assert!(steps("reference") <= steps("greedy"), "{sc}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn quick_table2_computes_every_cell_and_resumes() {
    let dir = temp_dir("t2");
    corral_ok(&[
        "experiment",
        "table2",
        "--quick",
        "--out",
        dir.to_str().unwrap(),
    ]);
    let cells = [("4v2-corridors", "nonlinear"), ("4v2-corridors", "greedy")];
    let methods = ["greedy", "full", "rag-only", "evolution-only", "aapc-apf"];
    check_table(
        &dir,
        &cells,
        &methods,
        &["full", "rag-only", "evolution-only"],
    );

    // Resume: one lost unit is recomputed, the rest are read back untouched.
    let lost = dir.join("units/4v2-corridors-greedy__aapc-apf__0.json");
    let before = std::fs::read_to_string(&lost).unwrap();
    let kept = dir.join("units/4v2-corridors-greedy__full__0.json");
    let kept_time = std::fs::metadata(&kept).unwrap().modified().unwrap();
    std::fs::remove_file(&lost).unwrap();
    std::fs::remove_file(dir.join("table.md")).unwrap();
    let log = resume(&dir, &[]);
    assert_eq!(log.matches("] 4v2-corridors").count(), 1, "{log}");
    let again = json(&lost);
    let first: serde_json::Value = serde_json::from_str(&before).unwrap();
    assert_eq!(
        again["eval"], first["eval"],
        "a scripted unit is deterministic"
    );
    assert_eq!(
        std::fs::metadata(&kept).unwrap().modified().unwrap(),
        kept_time
    );
    assert!(dir.join("table.md").exists());

    // More training seeds: only the new seeds' learning units run, and the
    // manifest records the change; fewer seeds are refused.
    let log = resume(&dir, &["--seeds", "2"]);
    assert_eq!(log.matches(" seed 1: ").count(), 8, "{log}");
    assert_eq!(log.matches("] 4v2-corridors").count(), 8, "{log}");
    let manifest = json(&dir.join("manifest.json"));
    assert_eq!(manifest["config"]["seeds"], 2);
    assert_eq!(manifest["extended"][0]["seeds"], 2);
    let csv = std::fs::read_to_string(dir.join("table.csv")).unwrap();
    assert!(csv.contains(",full,2,"), "{csv}");
    assert!(resume_fails(&dir, &["--seeds", "1"]).contains("not lower"));

    // A rerun of one row: its units (both seeds, both cells) run again and
    // the manifest records it; the other rows are left alone. Unknown or
    // absent rows are refused by name.
    let other = dir.join("units/4v2-corridors-greedy__rag-only__1.json");
    let other_time = std::fs::metadata(&other).unwrap().modified().unwrap();
    let log = resume(&dir, &["--rerun", "full"]);
    assert_eq!(log.matches("] 4v2-corridors").count(), 4, "{log}");
    assert_eq!(log.matches(" full seed ").count(), 4, "{log}");
    let manifest = json(&dir.join("manifest.json"));
    assert_eq!(manifest["reruns"][0]["methods"][0], "full");
    assert_eq!(
        std::fs::metadata(&other).unwrap().modified().unwrap(),
        other_time
    );
    for (bad, says) in [
        ("fool", "no method `fool`"),
        ("apollonius-qmix", "no `apollonius-qmix` row"),
    ] {
        let err = resume_fails(&dir, &["--rerun", bad]);
        assert!(err.contains(says), "{err}");
    }
    assert_eq!(
        json(&dir.join("manifest.json"))["reruns"]
            .as_array()
            .unwrap()
            .len(),
        1
    );

    // Resuming where retrieval would differ is refused. The model is pointed
    // at an empty folder: a table made with it cannot go on without it,
    // while one made without it (no model on this machine) goes on as it was.
    let manifest = json(&dir.join("manifest.json"));
    let was = manifest["retrieval"].as_str().unwrap().to_string();
    let empty = dir.join("no-model");
    std::fs::create_dir_all(&empty).unwrap();
    let mut without_model = Command::new(env!("CARGO_BIN_EXE_corral"));
    without_model
        .args(["experiment", "--resume", dir.to_str().unwrap()])
        .env("CORRAL_MODEL_DIR", &empty);
    if was.starts_with("fused") {
        let err = fails(&mut without_model);
        assert!(
            err.contains("would mix") && err.contains("no-model"),
            "{err}"
        );
    } else {
        succeeds(&mut without_model);
    }

    // A corrupt unit is named, not silently redone.
    std::fs::write(&kept, "{ not json").unwrap();
    let err = resume_fails(&dir, &[]);
    assert!(
        err.contains("full__0.json") && err.contains("corrupt"),
        "{err}"
    );
    // And a finished folder is not overwritten by a new run.
    let err = corral_fails(&[
        "experiment",
        "table2",
        "--quick",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(err.contains("--resume"));
    let _ = std::fs::remove_dir_all(&dir);
}
