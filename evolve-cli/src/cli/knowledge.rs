//! `corral knowledge`: build, query and evaluate the knowledge base.

use anyhow::Result;
use clap::{Subcommand, ValueEnum};
use corral_evolve::rag::{self, KnowledgeBase, queries};
use std::collections::BTreeSet;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    command: KnowledgeCommand,
    #[command(flatten)]
    base: BaseArgs,
}

#[derive(Subcommand)]
enum KnowledgeCommand {
    /// Chunk, index and embed the documents (cached) and list what was indexed.
    Build {
        /// Print every chunk (id, document, heading path, lines, text) as JSON.
        #[arg(long)]
        json: bool,
        /// Also write every chunk's embedding, keyed by its text and the
        /// model, to this file for later builds to reuse (the project ships
        /// knowledge/embeddings.bin so; scripts/embed-knowledge remakes it).
        #[arg(long, value_name = "FILE")]
        embeddings_out: Option<PathBuf>,
    },
    /// Print the best chunks for a query: ids, heading paths, scores, text.
    Query {
        /// What to look for.
        text: String,
        /// Chunks to return.
        #[arg(short, default_value_t = 5)]
        k: usize,
        /// Ranking.
        #[arg(long, value_enum, default_value_t = RankMode::Fused)]
        mode: RankMode,
        /// Print the hits as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Recall@k and MRR of every ranking on a labelled query set.
    Eval {
        /// The query set (TOML; default: the one shipped with the knowledge
        /// base, `knowledge/queries.toml`).
        #[arg(long)]
        queries: Option<PathBuf>,
        /// The cut-off for recall.
        #[arg(short, default_value_t = 5)]
        k: usize,
        /// Print the figures as JSON.
        #[arg(long)]
        json: bool,
        /// Also list, for the fused ranking, each query with an answer
        /// outside the top k and where its answers ranked.
        #[arg(long, conflicts_with = "json")]
        misses: bool,
    },
}

#[derive(clap::Args)]
struct BaseArgs {
    /// Also index this folder of Markdown or text files (repeatable).
    #[arg(long, global = true)]
    docs: Vec<PathBuf>,
    /// Leave out the documents shipped with Corral.
    #[arg(long, global = true)]
    no_shipped: bool,
    /// The embedding model's folder (default: $CORRAL_MODEL_DIR or models/all-MiniLM-L6-v2).
    #[arg(long, global = true)]
    model: Option<PathBuf>,
    /// Lexical retrieval only: do not load the model.
    #[arg(long, global = true)]
    lexical_only: bool,
    /// Where embeddings are cached (default: $CORRAL_CACHE_DIR or ~/.cache/corral).
    #[arg(long, global = true)]
    cache_dir: Option<PathBuf>,
}

impl BaseArgs {
    /// Builds the base, reporting rejected files and a lexical fallback once.
    fn open(&self) -> Result<KnowledgeBase> {
        let defaults = rag::Options::default();
        let mut dirs = if self.no_shipped {
            vec![]
        } else {
            defaults.dirs
        };
        dirs.extend(self.docs.iter().cloned());
        let options = rag::Options {
            dirs,
            model: (!self.lexical_only)
                .then(|| self.model.clone().or(defaults.model))
                .flatten(),
            cache_dir: self.cache_dir.clone().unwrap_or(defaults.cache_dir),
            embeddings: defaults.embeddings,
            leave_out: Vec::new(),
        };
        let base = KnowledgeBase::build(&options)?;
        for w in base.warnings() {
            eprintln!("corral: {w}");
        }
        Ok(base)
    }
}

#[derive(Clone, Copy, ValueEnum)]
enum RankMode {
    Fused,
    Lexical,
    Dense,
}

impl From<RankMode> for rag::Mode {
    fn from(m: RankMode) -> Self {
        match m {
            RankMode::Fused => rag::Mode::Fused,
            RankMode::Lexical => rag::Mode::Lexical,
            RankMode::Dense => rag::Mode::Dense,
        }
    }
}

pub fn run(a: Args) -> Result<()> {
    let mut base = a.base.open()?;
    match a.command {
        KnowledgeCommand::Build {
            json,
            embeddings_out,
        } => {
            build(&base, json)?;
            match embeddings_out {
                Some(file) => base.write_embeddings(&file),
                None => Ok(()),
            }
        }
        KnowledgeCommand::Query {
            text,
            k,
            mode,
            json,
        } => query(&base, &text, k, mode, json),
        KnowledgeCommand::Eval {
            queries,
            k,
            json,
            misses,
        } => eval(&mut base, queries.as_deref(), k, json, misses),
    }
}

fn build(base: &KnowledgeBase, json: bool) -> Result<()> {
    if json {
        let v: Vec<_> = base
            .chunks()
            .iter()
            .map(|c| {
                serde_json::json!({"id": c.id, "document": c.document,
                    "heading_path": c.heading_path, "lines": [c.lines.0, c.lines.1], "text": c.text})
            })
            .collect();
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    for c in base.chunks() {
        println!(
            "{:<64} {:>5} chars  {}",
            c.id,
            c.text.chars().count(),
            c.heading_line()
        );
    }
    let docs: BTreeSet<&str> = base.chunks().iter().map(|c| c.document.as_str()).collect();
    let dense = match &base.dense {
        rag::Dense::Cached(f) => format!("embeddings loaded from {}", f.display()),
        rag::Dense::Built { file, from_table } => format!(
            "embeddings built ({from_table} of them from the embeddings table), cached in {}",
            file.display()
        ),
        rag::Dense::Unavailable(_) | rag::Dense::Off => "lexical only".to_string(),
    };
    println!(
        "{} chunks from {} documents in {:.0} ms; {dense}",
        base.chunks().len(),
        docs.len(),
        base.build_time.as_secs_f64() * 1e3
    );
    if !base.rejected.is_empty() {
        anyhow::bail!(
            "{} files could not be indexed (see above)",
            base.rejected.len()
        );
    }
    Ok(())
}

fn query(base: &KnowledgeBase, text: &str, k: usize, mode: RankMode, json: bool) -> Result<()> {
    let hits = base.query(text, k, mode.into())?;
    if json {
        let v: Vec<_> = hits
            .iter()
            .map(|h| {
                serde_json::json!({"id": h.chunk.id, "heading_path": h.chunk.heading_path,
                    "score": h.score, "text": h.chunk.text})
            })
            .collect();
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    for (rank, h) in hits.iter().enumerate() {
        println!(
            "{}. {}  [{}]  score {:.4}\n{}\n",
            rank + 1,
            h.chunk.id,
            h.chunk.heading_line(),
            h.score,
            h.chunk.text
        );
    }
    Ok(())
}

fn eval(
    base: &mut KnowledgeBase,
    path: Option<&std::path::Path>,
    k: usize,
    json: bool,
    misses: bool,
) -> Result<()> {
    let set = match path {
        Some(path) => queries::load(path)?,
        None => queries::parse(queries::SHIPPED, "the shipped query set")?,
    };
    let rows = queries::evaluate_rankings(base, &set, k)?;
    if json {
        let v: serde_json::Map<_, _> = rows
            .iter()
            .map(|(n, s)| {
                let figures = serde_json::json!({"recall": s.recall, "mrr": s.mrr, "hit": s.hit});
                (n.clone(), figures)
            })
            .collect();
        println!("{}", serde_json::Value::Object(v));
    } else {
        println!("{} queries, {} chunks", set.len(), base.chunks().len());
        println!(
            "{:<13} {:>9} {:>6} {:>6}",
            "ranking",
            format!("recall@{k}"),
            "MRR",
            format!("hit@{k}")
        );
        for (n, s) in rows {
            println!("{n:<13} {:>9.3} {:>6.3} {:>6.3}", s.recall, s.mrr, s.hit);
        }
    }
    if misses {
        for o in queries::misses(base, &set, k)? {
            println!("\n{}", o.query.text);
            for (label, rank) in o.query.relevant.iter().zip(&o.ranks) {
                let at = rank.map_or("-".to_string(), |r| (r + 1).to_string());
                println!("  {at:>3}  {label}");
            }
        }
    }
    Ok(())
}
