//! The knowledge base: the embedder against the model's own implementation,
//! the cache, bad documents, the lexical fallback and retrieval quality on
//! the labelled query set. The model is fetched by `scripts/setup`.

mod common;

use common::bin::{fails, succeeds, temp_dir};

use corral_evolve::rag::{self, Dense, KnowledgeBase, Mode, Options, dense::Embedder};
use std::path::{Path, PathBuf};
use std::process::Command;

fn model() -> PathBuf {
    let dir = rag::dense::default_model_dir();
    assert!(
        dir.join("model.safetensors").is_file(),
        "the embedding model is missing from {}: run scripts/fetch-model",
        dir.display()
    );
    dir
}

/// A fresh folder `name` holding `files` (name, text).
fn docs(name: &str, files: &[(&str, &str)]) -> PathBuf {
    let dir = temp_dir(name);
    for (file, text) in files {
        std::fs::write(dir.join(file), text).unwrap();
    }
    dir
}

/// The base of `docs` alone, without the model (or with the one at
/// `model`), caching in `docs/cache`.
fn without_model(docs: &Path, model: Option<PathBuf>) -> KnowledgeBase {
    KnowledgeBase::build(&Options {
        dirs: vec![docs.to_path_buf()],
        model,
        cache_dir: docs.join("cache"),
        embeddings: None,
        leave_out: Vec::new(),
    })
    .unwrap()
}

/// `corral knowledge --no-shipped --docs docs` with `args` after.
fn knowledge(docs: &Path) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_corral"));
    c.args(["knowledge", "--no-shipped", "--docs"]).arg(docs);
    c
}

fn options(docs: &Path, cache: &Path) -> Options {
    Options {
        dirs: vec![docs.to_path_buf()],
        model: Some(model()),
        cache_dir: cache.to_path_buf(),
        embeddings: None,
        leave_out: Vec::new(),
    }
}

#[test]
fn embeddings_match_sentence_transformers() {
    let data: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(
            Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/minilm_reference.json"),
        )
        .unwrap(),
    )
    .unwrap();
    let sentences = data["sentences"].as_array().unwrap();
    let texts: Vec<&str> = sentences
        .iter()
        .map(|s| s["text"].as_str().unwrap())
        .collect();
    let embedder = Embedder::load(&model()).unwrap();
    let ours = embedder.embed(&texts).unwrap();
    for (s, v) in sentences.iter().zip(&ours) {
        let reference: Vec<f32> = s["embedding"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap() as f32)
            .collect();
        assert_eq!(v.len(), 384);
        let cos = rag::dense::cosine(v, &reference);
        let max_diff = v
            .iter()
            .zip(&reference)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0f32, f32::max);
        assert!(
            cos > 0.9999 && max_diff < 1e-3,
            "{:?}: cosine {cos}, max difference {max_diff}",
            s["text"]
        );
    }
}

#[test]
fn the_cache_is_reused_until_a_document_changes() {
    let docs = docs(
        "cache-docs",
        &[
            (
                "a.md",
                "# A\n\n## Ring\n\nSpace the pursuers evenly around the evader.\n",
            ),
            ("b.txt", "Capture bonuses end the episode.\n"),
        ],
    );
    let cache = temp_dir("cache");
    let first = KnowledgeBase::build(&options(&docs, &cache)).unwrap();
    let Dense::Built {
        file: first_file,
        from_table: 0,
    } = &first.dense
    else {
        panic!("{:?}", first.dense)
    };
    let again = KnowledgeBase::build(&options(&docs, &cache)).unwrap();
    assert_eq!(again.dense, Dense::Cached(first_file.clone()));
    let q = |b: &KnowledgeBase| -> Vec<(String, f32)> {
        b.query("evenly spaced ring", 3, Mode::Fused)
            .unwrap()
            .iter()
            .map(|h| (h.chunk.id.clone(), h.score))
            .collect()
    };
    assert_eq!(q(&first), q(&again));
    assert_eq!(q(&first)[0].0, "a/ring");
    // One edited word: a new key, embedded again.
    std::fs::write(docs.join("b.txt"), "Capture bonuses end an episode.\n").unwrap();
    let edited = KnowledgeBase::build(&options(&docs, &cache)).unwrap();
    let Dense::Built { file, .. } = &edited.dense else {
        panic!("an edited document must rebuild: {:?}", edited.dense)
    };
    assert_ne!(file, first_file);
    // A corrupt cache file is a miss, rebuilt, never an error.
    std::fs::write(file, b"CRLK\x01\x00").unwrap();
    let repaired = KnowledgeBase::build(&options(&docs, &cache)).unwrap();
    assert!(matches!(repaired.dense, Dense::Built { .. }));
    assert_eq!(
        KnowledgeBase::build(&options(&docs, &cache)).unwrap().dense,
        Dense::Cached(file.clone())
    );
}

#[test]
fn bad_files_are_named_and_left_out() {
    let docs = docs(
        "bad-docs",
        &[(
            "good.md",
            "# Good\n\nPure pursuit heads straight at the evader.\n",
        )],
    );
    let cache = temp_dir("bad-cache");
    let clean = KnowledgeBase::build(&options(&docs, &cache)).unwrap();
    std::fs::write(docs.join("empty.md"), "  \n\n").unwrap();
    std::fs::write(docs.join("binary.txt"), [0x89, b'P', b'N', b'G', 0, 0xff]).unwrap();
    std::fs::write(docs.join("huge.md"), vec![b'a'; 2 << 20]).unwrap();
    std::fs::write(docs.join("image.png"), [0u8; 16]).unwrap();
    let base = KnowledgeBase::build(&options(&docs, &cache)).unwrap();
    let mut reasons: Vec<String> = base
        .rejected
        .iter()
        .map(|r| {
            format!(
                "{}: {}",
                r.path.file_name().unwrap().to_string_lossy(),
                r.reason
            )
        })
        .collect();
    reasons.sort();
    assert_eq!(reasons.len(), 3, "{reasons:?}");
    assert!(reasons[0].starts_with("binary.txt") && reasons[0].contains("not UTF-8"));
    assert!(reasons[1].starts_with("empty.md") && reasons[1].contains("is empty"));
    assert!(reasons[2].starts_with("huge.md") && reasons[2].contains("over the limit"));
    // The index is the clean one, down to the cache entry it uses.
    let ids = |b: &KnowledgeBase| b.chunks().iter().map(|c| c.id.clone()).collect::<Vec<_>>();
    assert_eq!(ids(&base), ids(&clean));
    let Dense::Built { file: f, .. } = &clean.dense else {
        panic!()
    };
    assert_eq!(base.dense, Dense::Cached(f.clone()));
    // The command line names them and fails the build.
    let err = fails(knowledge(&docs).arg("--cache-dir").arg(&cache).arg("build"));
    assert!(
        err.contains("empty.md") && err.contains("binary.txt"),
        "{err}"
    );
}

#[test]
fn without_the_model_retrieval_is_lexical_and_says_so() {
    let docs = docs(
        "lexical-docs",
        &[("a.md", "# A\n\n## Ring\n\nSpace the pursuers evenly.\n")],
    );
    let base = without_model(&docs, Some(docs.join("no-such-model")));
    assert!(!base.has_dense());
    let warnings = base.warnings();
    assert_eq!(warnings.len(), 1, "{warnings:?}");
    let notice = &warnings[0];
    assert!(
        notice.contains("lexical only") && notice.contains("config.json"),
        "{notice}"
    );
    let hits = base.query("pursuers evenly", 5, Mode::Fused).unwrap();
    assert_eq!(hits[0].chunk.id, "a/ring");
    // Lexical by choice (no model asked for) is not worth a warning.
    let chosen = without_model(&docs, None);
    assert!(chosen.warnings().is_empty() && !chosen.has_dense());
    let out = succeeds(
        knowledge(&docs)
            .arg("--model")
            .arg(docs.join("no-such-model"))
            .args(["query", "ring", "-k", "1"]),
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.matches("lexical only").count(), 1, "{err}");
    assert!(String::from_utf8_lossy(&out.stdout).starts_with("1. a/ring"));
}

/// A `related` line lifts the sections it names with its own hit, both
/// ways, and a link to nothing is named once and otherwise ignored.
#[test]
fn related_sections_come_up_with_a_hit() {
    let docs = docs(
        "links-docs",
        &[
            (
                "a.md",
                "# A\n\n## Ring\n<!-- related: b/spacing | b/nowhere -->\n\nSpace the pursuers evenly around the evader.\n\n## Walls\n\nKeep off the arena edge.\n",
            ),
            (
                "b.md",
                "# B\n\n## Spacing\n\nPenalise teammates that crowd one another.\n",
            ),
        ],
    );
    let mut base = without_model(&docs, None);
    assert_eq!(
        base.dangling,
        [("a/ring".to_string(), "b/nowhere".to_string())]
    );
    let warnings = base.warnings();
    assert!(
        warnings.len() == 1 && warnings[0].contains("`b/nowhere`"),
        "{warnings:?}"
    );
    let ids = |base: &KnowledgeBase, q: &str| -> Vec<String> {
        let hits = base.query(q, 5, Mode::Lexical).unwrap();
        hits.iter().map(|h| h.chunk.id.clone()).collect()
    };
    assert_eq!(ids(&base, "evenly around"), ["a/ring", "b/spacing"]);
    // The link works from the named side too, and the hit stays first.
    assert_eq!(ids(&base, "crowd teammates"), ["b/spacing", "a/ring"]);
    assert!(!base.chunks()[1].text.contains("related"));
    base.follow_links = false;
    assert_eq!(ids(&base, "evenly around"), ["a/ring"]);
}

/// The shipped documents come embedded: with an empty cache (a fresh
/// machine) every shipped chunk's vector is found in
/// knowledge/embeddings.bin, and it is what the model makes of the chunk
/// now (to rounding: another CPU's kernels may round otherwise).
#[test]
fn the_shipped_embeddings_are_current() {
    let shipped = KnowledgeBase::build(&Options {
        cache_dir: temp_dir("table-cache"),
        ..Options::default()
    })
    .unwrap();
    let n = shipped.chunks().len();
    assert!(
        matches!(shipped.dense, Dense::Built { from_table, .. } if from_table == n),
        "{:?} of {n} chunks: knowledge/embeddings.bin is stale (run scripts/embed-knowledge)",
        shipped.dense
    );
    // One document embedded afresh, under its own name so its chunks keep
    // their ids and texts.
    let docs = temp_dir("table-docs");
    let name = "obstacles.md";
    std::fs::copy(rag::shipped_docs().join(name), docs.join(name)).unwrap();
    let fresh = KnowledgeBase::build(&options(&docs, &temp_dir("table-fresh"))).unwrap();
    assert!(fresh.chunks().len() >= 3);
    for c in fresh.chunks() {
        let (a, b) = (
            fresh.embedding(&c.id).unwrap(),
            shipped.embedding(&c.id).unwrap(),
        );
        let diff = a
            .iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0f32, f32::max);
        assert!(diff < 1e-5, "{}: the table's vector is {diff} away", c.id);
    }
}

/// A written table serves a later build; a corrupt one is no table (every
/// chunk embedded again), never an error.
#[test]
fn an_embeddings_table_is_reused_and_a_corrupt_one_only_costs_time() {
    let docs = docs(
        "table-own-docs",
        &[(
            "a.md",
            "# A\n\n## Ring\n\nSpace the pursuers evenly.\n\n## Walls\n\nKeep off the edge.\n",
        )],
    );
    let table = docs.join("table.bin");
    let first = KnowledgeBase::build(&options(&docs, &temp_dir("table-own-1"))).unwrap();
    first.write_embeddings(&table).unwrap();
    let with_table = |cache: &str| {
        KnowledgeBase::build(&Options {
            embeddings: Some(table.clone()),
            ..options(&docs, &temp_dir(cache))
        })
        .unwrap()
    };
    let n = first.chunks().len();
    let reused = with_table("table-own-2");
    assert!(
        matches!(reused.dense, Dense::Built { from_table, .. } if from_table == n),
        "{:?}",
        reused.dense
    );
    assert_eq!(reused.embedding("a/ring"), first.embedding("a/ring"));
    let bytes = std::fs::read(&table).unwrap();
    std::fs::write(&table, &bytes[..bytes.len() - 3]).unwrap();
    let rebuilt = with_table("table-own-3");
    assert!(
        matches!(rebuilt.dense, Dense::Built { from_table: 0, .. }),
        "{:?}",
        rebuilt.dense
    );
    assert_eq!(rebuilt.embedding("a/ring"), first.embedding("a/ring"));
}

/// The shipped base on its labelled query set: a guard against a change
/// that makes retrieval worse (measured: fused recall@5 0.80 with links and
/// 0.76 without, hit@5 0.975; the floors leave a margin for edits of the
/// documents).
#[test]
fn the_labelled_queries_are_answered() {
    let cache = temp_dir("shipped-cache");
    let mut base = KnowledgeBase::build(&Options {
        cache_dir: cache,
        ..Options::default()
    })
    .unwrap();
    assert!(base.rejected.is_empty(), "{:?}", base.rejected);
    assert!(base.dangling.is_empty(), "{:?}", base.dangling);
    let set = rag::queries::load(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../knowledge/queries.toml"),
    )
    .unwrap();
    assert!(set.len() >= 40);
    let fused = rag::queries::evaluate(&base, &set, Mode::Fused, 5).unwrap();
    let lexical = rag::queries::evaluate(&base, &set, Mode::Lexical, 5).unwrap();
    base.follow_links = false;
    let unlinked = rag::queries::evaluate(&base, &set, Mode::Fused, 5).unwrap();
    eprintln!("fused {fused:?}, lexical {lexical:?}, fused without links {unlinked:?}");
    assert!(fused.recall >= 0.75 && fused.hit >= 0.9, "fused {fused:?}");
    assert!(
        fused.mrr >= lexical.mrr,
        "fused {fused:?}, lexical {lexical:?}"
    );
    assert!(
        fused.recall > unlinked.recall,
        "links {fused:?}, without {unlinked:?}"
    );
}

/// `--no-paper-answers`: the shipped documents that retell the paper's
/// converged rewards are left out, so asking for the final 3v1 reward
/// brings none of their sections (nor, through the links of other
/// sections, which are not reported broken), while the full base answers
/// with them.
#[test]
fn the_paper_answers_can_be_left_out() {
    let cache = temp_dir("answers-cache");
    let full = KnowledgeBase::build(&Options {
        cache_dir: cache.clone(),
        ..Options::default()
    })
    .unwrap();
    let blind = KnowledgeBase::build(&Options {
        cache_dir: cache,
        leave_out: rag::PAPER_ANSWERS.iter().map(|d| d.to_string()).collect(),
        ..Options::default()
    })
    .unwrap();
    let answers = |base: &KnowledgeBase| {
        let hits = base
            .query(
                "What is the paper's final 3v1 pursuer reward?",
                6,
                Mode::Fused,
            )
            .unwrap();
        hits.iter()
            .filter(|h| {
                rag::PAPER_ANSWERS
                    .iter()
                    .any(|d| h.chunk.id.starts_with(&format!("{d}/")))
            })
            .count()
    };
    assert!(answers(&full) > 0);
    assert_eq!(answers(&blind), 0);
    assert!(blind.dangling.is_empty(), "{:?}", blind.dangling);
    assert!(blind.chunks().len() < full.chunks().len());
}

/// Every reward example in the documents is a program that passes the
/// contract checks, so the designer never retrieves broken code.
#[test]
fn the_documents_reward_examples_pass_their_checks() {
    use corral_trainer::reward::program::{CheckedProgram, Limits, sample_states};
    let scenario = corral_trainer::scenario_file::load("3v1", None).unwrap();
    let states = sample_states(&scenario.scenario, 4, 0).unwrap();
    let mut examples = 0;
    for entry in std::fs::read_dir(rag::shipped_docs()).unwrap() {
        let path = entry.unwrap().path();
        let text = std::fs::read_to_string(&path).unwrap();
        for block in text.split("```rhai\n").skip(1) {
            let code = block.split("\n```").next().unwrap();
            let result = CheckedProgram::check(code, Limits::default(), &states);
            assert!(
                result.is_ok(),
                "{}: {:?}\n{code}",
                path.display(),
                result.err()
            );
            examples += 1;
        }
    }
    assert!(examples >= 10, "{examples} examples");
}
