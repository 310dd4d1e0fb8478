//! The labelled query set: questions a designer asks, each with the
//! sections that answer it, and the retrieval figures computed on it.

use super::{KnowledgeBase, Mode, in_section as matches};
use anyhow::{Context, Result, bail};
use serde::Deserialize;
use std::path::Path;

/// One query and the ids of the sections that answer it. A label matches
/// the chunk with that id and the further parts of a split section
/// (`{id}.2`, ...).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LabelledQuery {
    /// What the designer asks.
    pub text: String,
    /// Chunk ids that answer it.
    pub relevant: Vec<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    query: Vec<LabelledQuery>,
}

/// The query set shipped with the knowledge base (`knowledge/queries.toml`).
pub const SHIPPED: &str = include_str!("../../../knowledge/queries.toml");

/// Reads a query set file (`[[query]] text = ".." relevant = [..]`).
pub fn load(path: &Path) -> Result<Vec<LabelledQuery>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    parse(&text, &path.display().to_string())
}

/// Parses a query set; `origin` names the text in errors.
pub fn parse(text: &str, origin: &str) -> Result<Vec<LabelledQuery>> {
    let file: File = toml::from_str(text).with_context(|| origin.to_string())?;
    for (i, q) in file.query.iter().enumerate() {
        if q.text.trim().is_empty() || q.relevant.is_empty() {
            bail!(
                "{origin}: query {} needs a text and at least one relevant id",
                i + 1
            );
        }
    }
    Ok(file.query)
}

/// Retrieval quality over a query set.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scores {
    /// Mean fraction of a query's relevant sections in its top `k`.
    pub recall: f64,
    /// Mean reciprocal rank of the first relevant chunk.
    pub mrr: f64,
    /// Fraction of queries with at least one relevant chunk in the top `k`.
    pub hit: f64,
}

/// Where one query's answers ranked.
#[derive(Clone, Debug)]
pub struct Ranking<'q> {
    /// The query.
    pub query: &'q LabelledQuery,
    /// For each of its labels, the 0-based rank of the first chunk it
    /// matches (`None` when the ranking does not hold it).
    pub ranks: Vec<Option<usize>>,
}

/// The rank of every label of every query under `mode`. A label that names
/// no chunk of the base is an error, so a renamed heading cannot go
/// unnoticed.
pub fn rankings<'q>(
    base: &KnowledgeBase,
    queries: &'q [LabelledQuery],
    mode: Mode,
) -> Result<Vec<Ranking<'q>>> {
    for q in queries {
        for label in &q.relevant {
            if !base.chunks().iter().any(|c| matches(label, &c.id)) {
                bail!(
                    "query {:?} names `{label}`, which is no chunk of the knowledge base",
                    q.text
                );
            }
        }
    }
    queries
        .iter()
        .map(|q| {
            let ranked = base.query(&q.text, base.chunks().len(), mode)?;
            let ranks = q
                .relevant
                .iter()
                .map(|l| ranked.iter().position(|h| matches(l, &h.chunk.id)))
                .collect();
            Ok(Ranking { query: q, ranks })
        })
        .collect()
}

/// Recall@`k` and MRR of `mode` on `queries`.
pub fn evaluate(
    base: &KnowledgeBase,
    queries: &[LabelledQuery],
    mode: Mode,
    k: usize,
) -> Result<Scores> {
    Ok(scores(&rankings(base, queries, mode)?, k))
}

/// Recall@`k`, MRR and hit@`k` of a set of rankings.
pub fn scores(rankings: &[Ranking<'_>], k: usize) -> Scores {
    let (mut recall, mut mrr, mut hit) = (0.0, 0.0, 0.0);
    for o in rankings {
        let found = o.ranks.iter().filter(|r| r.is_some_and(|r| r < k)).count();
        recall += found as f64 / o.ranks.len() as f64;
        if let Some(r) = o.ranks.iter().flatten().min() {
            mrr += 1.0 / (r + 1) as f64;
            hit += f64::from(u8::from(*r < k));
        }
    }
    let n = rankings.len().max(1) as f64;
    Scores {
        recall: recall / n,
        mrr: mrr / n,
        hit: hit / n,
    }
}

/// The figures of every ranking the base offers, named as `corral knowledge
/// eval` prints them: lexical, then dense and fused when it has a model;
/// then the same following links (`fused+links`, ...) when it has links.
/// The base's `follow_links` is left as it was.
pub fn evaluate_rankings(
    base: &mut KnowledgeBase,
    queries: &[LabelledQuery],
    k: usize,
) -> Result<Vec<(String, Scores)>> {
    let follow_links = base.follow_links;
    let rows = every_mode(base, queries, k);
    base.follow_links = follow_links;
    rows
}

fn every_mode(
    base: &mut KnowledgeBase,
    queries: &[LabelledQuery],
    k: usize,
) -> Result<Vec<(String, Scores)>> {
    let mut rows = Vec::new();
    for follow in [false, true] {
        if follow && !base.has_links() {
            continue;
        }
        base.follow_links = follow;
        for (name, mode) in [
            ("lexical", Mode::Lexical),
            ("dense", Mode::Dense),
            ("fused", Mode::Fused),
        ] {
            if mode != Mode::Lexical && !base.has_dense() {
                continue;
            }
            let name = if follow {
                format!("{name}+links")
            } else {
                name.to_string()
            };
            rows.push((name, evaluate(base, queries, mode, k)?));
        }
    }
    Ok(rows)
}

/// The queries with an answer outside the top `k` of the best ranking the
/// base offers (fused, or lexical without a model).
pub fn misses<'q>(
    base: &KnowledgeBase,
    queries: &'q [LabelledQuery],
    k: usize,
) -> Result<Vec<Ranking<'q>>> {
    let mode = if base.has_dense() {
        Mode::Fused
    } else {
        Mode::Lexical
    };
    let mut all = rankings(base, queries, mode)?;
    all.retain(|o| !o.ranks.iter().all(|r| r.is_some_and(|r| r < k)));
    Ok(all)
}
