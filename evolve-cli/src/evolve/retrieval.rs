//! The knowledge a run retrieves for its task: once, kept in
//! `knowledge.json` and reread on resume.

use crate::rag;
use crate::run_dir::evolve::{EvolveConfig, Knowledge, Retrieval, RetrievalQuery, Task};
use anyhow::Result;

/// The queries the knowledge is retrieved with: the task, then one per
/// kind of component the designer will want examples of.
fn knowledge_queries(task: &Task) -> Vec<String> {
    let mut q = vec![
        format!("design a reward for {}", task.describe()),
        "reward component rewarding pursuers for closing the distance to the evader".into(),
        "capture bonus reward component".into(),
        "surround the evader reward component with even angular spacing".into(),
        "time penalty reward component to capture sooner".into(),
        "collision penalty between pursuers reward component".into(),
    ];
    if task.evaders > 1 {
        q.push(
            "reward component assigning pursuers to evaders, balanced pair assignment code".into(),
        );
    }
    if task.obstacles > 0 {
        q.push("obstacle clearance reward component".into());
    }
    q
}

pub(super) fn retrieve(cfg: &EvolveConfig, task: &Task) -> Result<(Vec<Knowledge>, Retrieval)> {
    let defaults = rag::Options::default();
    let mut dirs = defaults.dirs.clone();
    dirs.extend(cfg.docs.iter().cloned());
    let leave_out = if cfg.paper_answers {
        Vec::new()
    } else {
        rag::PAPER_ANSWERS.iter().map(|d| d.to_string()).collect()
    };
    let base = rag::KnowledgeBase::build(&rag::Options {
        dirs,
        leave_out,
        ..defaults
    })?;
    for w in base.warnings() {
        eprintln!("corral: {w}");
    }
    let mut out: Vec<Knowledge> = Vec::new();
    let mut log = Vec::new();
    for (i, q) in knowledge_queries(task).into_iter().enumerate() {
        let k = if i == 0 { cfg.knowledge_k } else { 2 };
        let hits = base.query(&q, k, rag::Mode::Fused)?;
        log.push(RetrievalQuery {
            hits: hits.iter().map(|h| h.chunk.id.clone()).collect(),
            query: q,
        });
        for h in hits {
            if !out.iter().any(|x| x.id == h.chunk.id) {
                out.push(Knowledge {
                    id: h.chunk.id.clone(),
                    heading: h.chunk.heading_line(),
                    text: h.chunk.text.clone(),
                });
            }
        }
    }
    let dense = format!("{:?}", base.dense);
    Ok((
        out,
        Retrieval::Queries {
            dense,
            queries: log,
        },
    ))
}
