//! The offline designer: knowledge-grounded evolution with no network.
//!
//! Its genes are reward components taken from the retrieved knowledge (every
//! retrieved chunk with a reward program that passes its checks becomes one),
//! each with a weight and an optional adjustment of one of its constants. The
//! first generation composes a closing term, a capture bonus and, per
//! candidate, one more retrieved component. Later generations start from the
//! best program's genome (its `genome.json`) and apply the edits the
//! paper observes its LLM making: weight adjustment, component adjustment,
//! new component, component removal, chosen from the feedback (a capture
//! bonus that drowns the dense terms, time penalties outweighing the closing
//! term, low capture rate, a dominant or constant component, bunching,
//! collisions, slow captures) first, then at random, so the candidates of a
//! generation differ.

mod genes;
mod proposals;

use super::{Designer, Knowledge, Reply, Request, Stage};
use crate::run_dir::evolve::Review;
use anyhow::Result;
use corral_core::{BasePolicy, Rng, Scenario};
use corral_trainer::reward::program::{CheckedProgram, Limits, ProgramState, sample_states};
use genes::{BASIC, Component, Gene, Kind, compose, float_literals, genes_of, kind_of, prose};

/// The offline designer.
pub struct Offline {
    probe: Vec<ProgramState>,
    evaders: usize,
    /// The actors choose their targets: rewards pay the team only.
    team_only: bool,
}

impl Offline {
    /// A designer for `scenario` (whose states it probes components on)
    /// whose programs train actors of the form `actor`.
    ///
    /// Under a target choice it leaves out every term that pays a pursuer
    /// for its distance to an evader (closing, proximity, lead, the pair
    /// assignment): fine-tuning the planner's split with the expert reward,
    /// which pays each pursuer for closing on its nearest evader, drifted
    /// back to greedy pursuit's assignment (4v2: 26.9 to 29.9 steps over
    /// 300k transitions), while a capture bonus and a time cost held it and
    /// added a little (`results/README.md`, "The target-choice actor").
    pub fn new(scenario: &Scenario, actor: BasePolicy) -> Result<Self> {
        Ok(Self {
            probe: sample_states(scenario, 2, 0)?,
            evaders: scenario.evaders(),
            team_only: actor == BasePolicy::TargetChoice,
        })
    }

    /// The components a program can be built from: every retrieved chunk's
    /// program that passes its checks, else the basic ones. Under a target
    /// choice only the team's terms, and the basic capture bonus and time
    /// cost where retrieval gave none of their kind, so a first program
    /// always has both.
    fn library(&self, knowledge: &[Knowledge]) -> Vec<Component> {
        let mut out = self.retrieved(knowledge);
        if self.team_only {
            out.retain(|c| !matches!(c.kind, Kind::Closing | Kind::Assignment));
        }
        let basic = BASIC.iter().map(|&(id, title, code)| Component {
            id: id.into(),
            title: title.into(),
            why: title.into(),
            code: code.into(),
            kind: kind_of(id),
            names: self.names(code).unwrap_or_default(),
        });
        if self.team_only {
            for c in basic {
                if matches!(c.kind, Kind::Capture | Kind::Time)
                    && !out.iter().any(|x| x.kind == c.kind)
                {
                    out.push(c);
                }
            }
        } else if out.is_empty() {
            out.extend(basic);
        }
        out
    }

    /// Every retrieved chunk's program that passes its checks.
    fn retrieved(&self, knowledge: &[Knowledge]) -> Vec<Component> {
        let mut out = Vec::new();
        for k in knowledge {
            let Ok(code) = super::extract_program(&k.text) else {
                continue;
            };
            let Some(names) = self.names(&code) else {
                continue;
            };
            let why = prose(&k.text);
            let title = k
                .heading
                .rsplit(" > ")
                .next()
                .unwrap_or(&k.heading)
                .to_string();
            let kind = kind_of(&format!("{title} {}", names.join(" ")));
            out.push(Component {
                id: k.id.clone(),
                title,
                why,
                code,
                names,
                kind,
            });
        }
        out
    }

    /// The component names `code` returns, if it passes its checks.
    fn names(&self, code: &str) -> Option<Vec<String>> {
        let checked = CheckedProgram::check(code, Limits::default(), &self.probe).ok()?;
        Some(checked.names())
    }

    fn first_generation(&self, lib: &[Component], candidate: usize) -> (Vec<Gene>, String) {
        let gene = |c: &Component| Gene {
            id: c.id.clone(),
            weight: 1.0,
            tweak: None,
        };
        let mut genes: Vec<Gene> = Vec::new();
        let (first, mut note) = if self.team_only {
            (
                [Kind::Capture, Kind::Time],
                "the team's capture and time terms (the actors choose their targets, so no term pays a pursuer for closing on one)".to_string(),
            )
        } else {
            (
                [Kind::Closing, Kind::Capture],
                "the closing and capture terms the knowledge suggests first".to_string(),
            )
        };
        for kind in first {
            if let Some(c) = lib.iter().find(|c| c.kind == kind) {
                genes.push(gene(c));
            }
        }
        let extras: Vec<&Component> = lib
            .iter()
            .filter(|c| !genes.iter().any(|g| g.id == c.id))
            .collect();
        if candidate > 0 && !extras.is_empty() {
            let c = extras[(candidate - 1) % extras.len()];
            genes.push(gene(c));
            note = format!("{note}, plus `{}`", c.title);
        }
        if genes.is_empty() {
            genes.push(gene(&lib[0]));
        }
        (genes, note)
    }

    /// The edit after a failed review: without the genes whose components
    /// it blames (a capture bonus stays), or a random edit when that leaves
    /// nothing or changes nothing. A result the run has tried already (the
    /// other candidates of a generation are often stopped for the same
    /// term) gets a random edit on top, so that it does not train twice.
    fn revise(
        &self,
        lib: &[Component],
        genes: &[Gene],
        review: &Review,
        tried: &[Vec<Gene>],
        rng: &mut Rng,
    ) -> (Vec<Gene>, String) {
        let blamed = review.blamed();
        let hit = |g: &Gene| {
            lib.iter().find(|c| c.id == g.id).is_some_and(|c| {
                c.kind != Kind::Capture
                    && c.names.iter().any(|n| {
                        blamed.iter().any(|b| {
                            b == n
                                || b.strip_prefix(n.as_str())
                                    .is_some_and(|r| r.starts_with('_'))
                        })
                    })
            })
        };
        // The review's first reason says why, for the program's comments.
        let why = review
            .steps
            .iter()
            .find(|s| !s.passed)
            .map_or(String::new(), |s| {
                format!(
                    "{}: {}",
                    s.step.title(),
                    s.notes.first().map_or("", String::as_str)
                )
            });
        let kept: Vec<Gene> = genes.iter().filter(|g| !hit(g)).cloned().collect();
        let (mut out, mut note) = if kept.is_empty() || kept.len() == genes.len() {
            let (g, n) = self.random_edit(lib, genes, rng);
            (g, format!("{n} (revision after the review, {why})"))
        } else {
            let dropped: Vec<String> = genes
                .iter()
                .filter(|g| hit(g))
                .map(|g| format!("`{}`", g.id))
                .collect();
            (
                kept,
                format!(
                    "component removed after the review: {} ({why})",
                    dropped.join(", ")
                ),
            )
        };
        for _ in 0..32 {
            if !tried.contains(&out) {
                break;
            }
            let (g, n) = self.random_edit(lib, &out, rng);
            note = format!("{note}, then {n}, as that was tried already");
            out = g;
        }
        (out, note)
    }

    /// A random edit: the four operations with equal odds.
    fn random_edit(&self, lib: &[Component], genes: &[Gene], rng: &mut Rng) -> (Vec<Gene>, String) {
        for _ in 0..32 {
            let mut v = genes.to_vec();
            let pick = (rng.unit_f32() * v.len() as f32) as usize % v.len().max(1);
            let note = match (rng.unit_f32() * 4.0) as u32 {
                0 => {
                    let f = [0.5, 0.7, 1.5, 2.0][(rng.unit_f32() * 4.0) as usize % 4];
                    v[pick].weight *= f;
                    format!("weight adjustment: `{}` x{f}", v[pick].id)
                }
                1 => {
                    let consts = lib
                        .iter()
                        .find(|c| c.id == v[pick].id)
                        .map_or(0, |c| float_literals(&c.code).len());
                    if consts == 0 {
                        continue;
                    }
                    let at = (rng.unit_f32() * consts as f32) as usize % consts;
                    let f = [0.5, 0.8, 1.25, 2.0][(rng.unit_f32() * 4.0) as usize % 4];
                    v[pick].tweak = Some((at, f));
                    format!(
                        "component adjustment: constant {at} of `{}` x{f}",
                        v[pick].id
                    )
                }
                2 => {
                    let free: Vec<&Component> = lib
                        .iter()
                        .filter(|c| !v.iter().any(|g| g.id == c.id))
                        .collect();
                    if free.is_empty() {
                        continue;
                    }
                    let c = free[(rng.unit_f32() * free.len() as f32) as usize % free.len()];
                    v.push(Gene {
                        id: c.id.clone(),
                        weight: 1.0,
                        tweak: None,
                    });
                    format!("new component: `{}`", c.title)
                }
                _ => {
                    let k = lib.iter().find(|c| c.id == v[pick].id).map(|c| c.kind);
                    if v.len() < 2 || k == Some(Kind::Capture) {
                        continue;
                    }
                    let g = v.remove(pick);
                    format!("component removed: `{}`", g.id)
                }
            };
            if v != genes {
                return (v, note);
            }
        }
        let mut v = genes.to_vec();
        v[0].weight *= 1.5;
        let note = format!("weight adjustment: `{}` x1.5", v[0].id);
        (v, note)
    }
}

impl Designer for Offline {
    fn name(&self) -> String {
        "offline".into()
    }

    fn design(&mut self, req: &Request<'_>) -> Result<Reply> {
        let lib = self.library(req.knowledge);
        let mut rng = Rng::new(req.seed);
        let inherited = req
            .parent
            .and_then(|p| genes_of(p.genome.as_ref()).map(|g| (p, g)));
        let (genes, note) = match (req.stage, inherited) {
            (Stage::Initial, _) | (_, None) if req.attempt == 0 => {
                self.first_generation(&lib, req.candidate)
            }
            (Stage::Feedback, Some((parent, g))) => {
                let g: Vec<Gene> = g
                    .into_iter()
                    .filter(|x| lib.iter().any(|c| c.id == x.id))
                    .collect();
                // The first suggested edit nobody has tried yet (earlier
                // candidates of this generation included), else a random one.
                let tried: Vec<Vec<Gene>> = req
                    .tried
                    .iter()
                    .filter_map(|t| genes_of(t.genome.as_ref()))
                    .collect();
                let fresh = self
                    .proposals(&lib, &g, parent, &tried)
                    .into_iter()
                    .find(|(genes, _)| !tried.contains(genes));
                match fresh {
                    Some(p) => p,
                    None => {
                        let mut edit = self.random_edit(&lib, &g, &mut rng);
                        for _ in 0..32 {
                            if !tried.contains(&edit.0) {
                                break;
                            }
                            edit = self.random_edit(&lib, &g, &mut rng);
                        }
                        edit
                    }
                }
            }
            // The review stopped the last program: drop the components it
            // blames, else edit that program at random.
            (Stage::Revise, _) => {
                let failed = req.review.and_then(|(r, g)| genes_of(g).map(|g| (r, g)));
                let tried: Vec<Vec<Gene>> = req
                    .tried
                    .iter()
                    .filter_map(|t| genes_of(t.genome.as_ref()))
                    .collect();
                match failed {
                    Some((review, genes)) => self.revise(&lib, &genes, review, &tried, &mut rng),
                    None => self.first_generation(&lib, req.candidate),
                }
            }
            // A repair: the last program failed its checks; edit its
            // parent (or the first design) at random instead.
            (_, inherited) => {
                let base = inherited
                    .map(|(_, g)| g)
                    .unwrap_or_else(|| self.first_generation(&lib, req.candidate).0);
                let (g, n) = self.random_edit(&lib, &base, &mut rng);
                (
                    g,
                    format!("{n} (repair after: {})", req.failure.map_or("", |f| f.1)),
                )
            }
        };
        let mut header = vec![
            format!("Reward for {}.", req.task.describe()),
            format!(
                "Offline designer, generation {}, candidate {}: {} components from {} retrieved ones.",
                req.iteration,
                req.candidate,
                genes.len(),
                lib.len()
            ),
        ];
        header.push(match req.parent {
            Some(p) => format!(
                "Change from {} (success {:.1}%, {:.2} steps): {note}.",
                p.label,
                100.0 * p.eval.success_rate,
                p.eval.mean_capture_steps
            ),
            None => format!("Design: {note}."),
        });
        let program = compose(&lib, &genes, &header)?;
        Ok(Reply {
            text: format!("```rhai\n{program}```\n"),
            genome: Some(serde_json::to_value(&genes)?),
            ..Reply::default()
        })
    }
}

#[cfg(test)]
mod tests;
