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

/// Reads a query set (`[[query]] text = ".." relevant = [..]`).
pub fn load(path: &Path) -> Result<Vec<LabelledQuery>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let file: File = toml::from_str(&text).with_context(|| format!("{}", path.display()))?;
    for (i, q) in file.query.iter().enumerate() {
        if q.text.trim().is_empty() || q.relevant.is_empty() {
            bail!(
                "{}: query {} needs a text and at least one relevant id",
                path.display(),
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
pub struct Outcome<'q> {
    /// The query.
    pub query: &'q LabelledQuery,
    /// For each of its labels, the 0-based rank of the first chunk it
    /// matches (`None` when the ranking does not hold it).
    pub ranks: Vec<Option<usize>>,
}

/// The rank of every label of every query under `mode`. A label that names
/// no chunk of the base is an error, so a renamed heading cannot go
/// unnoticed.
pub fn outcomes<'q>(
    base: &KnowledgeBase,
    queries: &'q [LabelledQuery],
    mode: Mode,
) -> Result<Vec<Outcome<'q>>> {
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
            Ok(Outcome { query: q, ranks })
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
    Ok(scores(&outcomes(base, queries, mode)?, k))
}

/// Recall@`k`, MRR and hit@`k` of a set of outcomes.
pub fn scores(outcomes: &[Outcome<'_>], k: usize) -> Scores {
    let (mut recall, mut mrr, mut hit) = (0.0, 0.0, 0.0);
    for o in outcomes {
        let found = o.ranks.iter().filter(|r| r.is_some_and(|r| r < k)).count();
        recall += found as f64 / o.ranks.len() as f64;
        if let Some(r) = o.ranks.iter().flatten().min() {
            mrr += 1.0 / (r + 1) as f64;
            hit += f64::from(u8::from(*r < k));
        }
    }
    let n = outcomes.len().max(1) as f64;
    Scores {
        recall: recall / n,
        mrr: mrr / n,
        hit: hit / n,
    }
}
