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

use super::{Designer, Knowledge, Parent, Reply, Request, Stage};
use crate::run_dir::evolve::Review;
use anyhow::{Result, bail};
use corral_core::{BasePolicy, Rng, Scenario};
use corral_trainer::reward::program::{CheckedProgram, Limits, ProgramState, sample_states};
use serde::{Deserialize, Serialize};

/// What a component is for, read from its names and heading.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    Closing,
    Capture,
    Formation,
    Time,
    Collision,
    Obstacle,
    Assignment,
    Other,
}

fn kind_of(text: &str) -> Kind {
    let t = text.to_lowercase();
    let has = |words: &[&str]| words.iter().any(|w| t.contains(w));
    if has(&["capture", "catch"]) {
        Kind::Capture
    } else if has(&["collision", "contact"]) {
        Kind::Collision
    } else if has(&["obstacle", "clearance"]) {
        Kind::Obstacle
    } else if has(&["assign", "pair"]) {
        Kind::Assignment
    } else if has(&[
        "surround",
        "spacing",
        "bunch",
        "formation",
        "encircl",
        "apollonius",
    ]) {
        Kind::Formation
    } else if has(&["time", "idle", "timeout"]) {
        Kind::Time
    } else if has(&[
        "closing",
        "distance",
        "approach",
        "proximity",
        "potential",
        "lead",
    ]) {
        Kind::Closing
    } else {
        Kind::Other
    }
}

/// A usable component.
#[derive(Clone, Debug)]
struct Component {
    id: String,
    title: String,
    why: String,
    code: String,
    names: Vec<String>,
    kind: Kind,
}

/// Without retrieval (`--no-rag`) the designer knows only these.
const BASIC: [(&str, &str, &str); 3] = [
    (
        "basic/distance",
        "distance to the nearest evader",
        "fn reward(s) {\n    let out = [];\n    for i in 0..s.n_pursuers {\n        let d = 1e9;\n        for j in 0..s.n_evaders {\n            if !s.captured(j) { d = min(d, s.distance(i, j)); }\n        }\n        out.push(if d < 1e9 { -d } else { 0.0 });\n    }\n    #{ distance: out }\n}",
    ),
    (
        "basic/capture",
        "a bonus per capture",
        "fn reward(s) {\n    #{ capture: 10.0 * s.captures_now }\n}",
    ),
    (
        "basic/time",
        "a cost per step while an evader is free",
        "fn reward(s) {\n    #{ time: -0.1 }\n}",
    ),
];

/// One gene: a component, its weight, and optionally one of its constants
/// scaled.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct Gene {
    id: String,
    weight: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    tweak: Option<(usize, f64)>,
}

/// A capture bonus holding more than this share of the reward's magnitude
/// is shrunk or dropped. Bonuses near half did well in the measurements
/// (94-98% success in 4v2 beside a minus-distance term); from three quarters
/// up they did not.
const BONUS_SHARE: f64 = 0.5;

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

    /// Edits of `genes` suggested by the feedback, most pressing first.
    fn proposals(
        &self,
        lib: &[Component],
        genes: &[Gene],
        parent: &Parent,
        tried: &[Vec<Gene>],
    ) -> Vec<(Vec<Gene>, String)> {
        let comp = |id: &str| lib.iter().find(|c| c.id == id);
        let kind = |g: &Gene| comp(&g.id).map_or(Kind::Other, |c| c.kind);
        let has = |k: Kind| genes.iter().any(|g| kind(g) == k);
        // A bonus this run dropped on purpose is not added back.
        let had_capture = tried.iter().flatten().any(|g| kind(g) == Kind::Capture);
        let add = |k: Kind| -> Option<Vec<Gene>> {
            let c = lib
                .iter()
                .find(|c| c.kind == k && !genes.iter().any(|g| g.id == c.id))?;
            let mut v = genes.to_vec();
            v.push(Gene {
                id: c.id.clone(),
                weight: 1.0,
                tweak: None,
            });
            Some(v)
        };
        let scale = |k: Kind, f: f64| -> Option<Vec<Gene>> {
            let mut v = genes.to_vec();
            let g = v.iter_mut().find(|g| kind(g) == k)?;
            g.weight *= f;
            Some(v)
        };
        let (e, a) = (&parent.eval, &parent.analysis);
        let mut out: Vec<(Option<Vec<Gene>>, String)> = Vec::new();
        // A kind's share of the reward's magnitude (all its genes' names).
        let share_of = |k: Kind| -> f64 {
            a.components
                .iter()
                .filter(|c| {
                    genes.iter().any(|g| {
                        kind(g) == k && comp(&g.id).is_some_and(|x| x.names.contains(&c.name))
                    })
                })
                .map(|c| c.share)
                .sum()
        };
        let capture_share = share_of(Kind::Capture);
        // The knowledge: keep time penalties below the closing term (where
        // there is one).
        let time_outweighs =
            !self.team_only && has(Kind::Time) && share_of(Kind::Time) >= share_of(Kind::Closing);
        // A bonus holding most of the magnitude drowns the dense terms once
        // the learner scales returns by their spread. Measured in 4v2 with a
        // closing term: a bonus of 250 gave 58% success, 2.5 gave 90%, none
        // 99% (knowledge/docs/failure-modes.md). So shrink it to a tenth of
        // the magnitude, or drop it.
        if capture_share > BONUS_SHARE {
            let f = (1.0 - capture_share) / (9.0 * capture_share);
            let why = format!(
                "it holds {:.0}% of the reward's magnitude and drowns the dense terms",
                100.0 * capture_share
            );
            out.push((
                scale(Kind::Capture, f),
                format!(
                    "weight adjustment: capture bonus x{f:.4} to a tenth of the magnitude, {why}"
                ),
            ));
            // A formation term pays while the evader is free, so once no
            // bonus outweighs it, it pays hovering: it goes with the bonus.
            // Measured with plain MADDPG (3v1 greedy, seed 0: the closing
            // term alone closed 44% of the gap); under the residual learner
            // it made all four candidates worse (results/README.md, "The
            // designer's edits, measured").
            let without: Vec<Gene> = genes
                .iter()
                .filter(|g| !matches!(kind(g), Kind::Capture | Kind::Formation))
                .cloned()
                .collect();
            if !without.is_empty() {
                let what = if has(Kind::Formation) {
                    "the capture bonus and the formation terms"
                } else {
                    "the capture bonus"
                };
                out.push((Some(without), format!("component removed: {what}, {why}")));
            }
            let dense: Vec<Gene> = genes
                .iter()
                .filter(|g| !matches!(kind(g), Kind::Capture | Kind::Time))
                .cloned()
                .collect();
            if time_outweighs && !dense.is_empty() {
                out.push((
                    Some(dense),
                    format!(
                        "component removed: the capture bonus and the time penalties, {why}, and without it the penalties would outweigh the closing term"
                    ),
                ));
            }
        } else if time_outweighs {
            out.push((
                scale(Kind::Time, 0.5),
                "weight adjustment: time penalties x0.5, they outweigh the closing term".into(),
            ));
        }
        // With several evaders, closing on the nearest one is greedy
        // pursuit's own assignment, which sends every pursuer after the same
        // evader; an assignment term splits the team instead.
        if self.evaders > 1
            && !has(Kind::Assignment)
            && let Some(c) = lib.iter().find(|c| c.kind == Kind::Assignment)
        {
            let mut v: Vec<Gene> = genes
                .iter()
                .filter(|g| kind(g) != Kind::Closing)
                .cloned()
                .collect();
            v.push(Gene {
                id: c.id.clone(),
                weight: 1.0,
                tweak: None,
            });
            out.push((
                Some(v),
                format!(
                    "new component: `{}` in place of the closing term, {} evaders and closing on the nearest sends every pursuer after the same one",
                    c.title, self.evaders
                ),
            ));
        }
        if e.success_rate < 0.95 {
            let why = format!("capture rate {:.1}% is low", 100.0 * e.success_rate);
            if has(Kind::Capture) {
                if capture_share <= BONUS_SHARE {
                    out.push((
                        scale(Kind::Capture, 2.0),
                        format!("weight adjustment: capture bonus x2, {why}"),
                    ));
                }
            } else if !had_capture {
                out.push((
                    add(Kind::Capture),
                    format!("new component: a capture bonus, {why}"),
                ));
            }
        }
        for c in &a.components {
            let Some(pos) = genes
                .iter()
                .position(|g| comp(&g.id).is_some_and(|x| x.names.contains(&c.name)))
            else {
                continue;
            };
            // Halving the only component changes nothing: the learner
            // scales rewards.
            if c.share > crate::analyzer::DOMINANT
                && kind(&genes[pos]) != Kind::Capture
                && genes.len() > 1
            {
                let mut v = genes.to_vec();
                v[pos].weight *= 0.5;
                out.push((
                    Some(v),
                    format!(
                        "weight adjustment: `{}` x0.5, it dominates ({:.0}% of the magnitude)",
                        c.name,
                        100.0 * c.share
                    ),
                ));
            }
            if c.relative_std < crate::analyzer::CONSTANT && c.sparsity > 0.99 && genes.len() > 1 {
                let mut v = genes.to_vec();
                v.remove(pos);
                out.push((
                    Some(v),
                    format!("component removed: `{}` never changes", c.name),
                ));
            }
        }
        // No formation term without a bonus (see above).
        if e.bunched_share > 0.25 && has(Kind::Capture) {
            let why = format!(
                "pursuers bunched at {:.0}% of steps",
                100.0 * e.bunched_share
            );
            if has(Kind::Formation) {
                out.push((
                    scale(Kind::Formation, 1.5),
                    format!("weight adjustment: formation term x1.5, {why}"),
                ));
            } else {
                out.push((
                    add(Kind::Formation),
                    format!("new component: a formation term, {why}"),
                ));
            }
        }
        if e.contacts_per_trial > 0.5 {
            let why = format!("{:.1} teammate contacts per trial", e.contacts_per_trial);
            if has(Kind::Collision) {
                out.push((
                    scale(Kind::Collision, 2.0),
                    format!("weight adjustment: collision penalty x2, {why}"),
                ));
            } else {
                out.push((
                    add(Kind::Collision),
                    format!("new component: a collision penalty, {why}"),
                ));
            }
        }
        let slow = format!(
            "mean capture steps {:.2}: capture sooner",
            e.mean_capture_steps
        );
        if has(Kind::Capture) && !has(Kind::Formation) {
            out.push((
                add(Kind::Formation),
                format!("new component: a formation term, {slow}"),
            ));
        }
        if !has(Kind::Time) {
            out.push((
                add(Kind::Time),
                format!("new component: a time penalty, {slow}"),
            ));
        }
        out.push((
            scale(Kind::Closing, 1.5),
            format!("weight adjustment: closing term x1.5, {slow}"),
        ));
        out.into_iter()
            .filter_map(|(g, why)| g.filter(|g| g != genes).map(|g| (g, why)))
            .collect()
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

/// The prose of a chunk: its text outside code fences, first sentences.
fn prose(text: &str) -> String {
    let mut out = String::new();
    let mut fence = false;
    for line in text.lines() {
        if line.trim_start().starts_with("```") {
            fence = !fence;
            continue;
        }
        if !fence && !line.trim_start().starts_with('#') && !line.trim().is_empty() {
            out.push_str(line.trim());
            out.push(' ');
        }
    }
    // Two sentences: a full stop followed by a capital (so "eq. 10" stays).
    let ends: Vec<usize> = out
        .match_indices(". ")
        .filter(|(i, _)| out[i + 2..].starts_with(|c: char| c.is_uppercase()))
        .map(|(i, _)| i + 1)
        .collect();
    let end = ends.get(1).copied().unwrap_or(out.len());
    out[..end].trim().to_string()
}

/// Byte ranges of the float literals of `code` outside `//` comments.
fn float_literals(code: &str) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut offset = 0;
    for line in code.split_inclusive('\n') {
        let body = line.split("//").next().unwrap_or("");
        let b = body.as_bytes();
        let mut i = 0;
        while i < b.len() {
            let starts = b[i].is_ascii_digit()
                && (i == 0
                    || !(b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_' || b[i - 1] == b'.'));
            if starts {
                let s = i;
                while i < b.len() && (b[i].is_ascii_digit() || b[i] == b'.') {
                    i += 1;
                }
                let lit = &body[s..i];
                if lit.contains('.')
                    && !lit.ends_with('.')
                    && !(i < b.len() && b[i].is_ascii_alphabetic())
                {
                    out.push((offset + s, offset + i));
                }
            } else {
                i += 1;
            }
        }
        offset += line.len();
    }
    out
}

/// `code` with its functions renamed `{prefix}{name}` (calls too, but not
/// method calls such as `s.distance(..)`).
fn prefix_functions(code: &str, prefix: &str) -> String {
    let names: Vec<String> = code
        .split("fn ")
        .skip(1)
        .filter_map(|rest| {
            let n: String = rest
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_')
                .collect();
            (!n.is_empty()).then_some(n)
        })
        .collect();
    let mut out = String::with_capacity(code.len());
    let b = code.as_bytes();
    let mut i = 0;
    while i < b.len() {
        let ident_start = (b[i].is_ascii_alphabetic() || b[i] == b'_')
            && (i == 0 || !(b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_'));
        if ident_start {
            let s = i;
            while i < b.len() && (b[i].is_ascii_alphanumeric() || b[i] == b'_') {
                i += 1;
            }
            let word = &code[s..i];
            let called = code[i..].trim_start().starts_with('(');
            let method = s > 0 && b[s - 1] == b'.';
            if called && !method && names.iter().any(|n| n == word) {
                out.push_str(prefix);
            }
            out.push_str(word);
        } else {
            let ch = code[i..].chars().next().unwrap_or(' ');
            out.push(ch);
            i += ch.len_utf8();
        }
    }
    out
}

/// Writes the program of `genes`, reasoning first.
fn compose(lib: &[Component], genes: &[Gene], header: &[String]) -> Result<String> {
    let mut out = String::new();
    for line in header {
        out.push_str(&format!("// {line}\n"));
    }
    out.push_str("//\n// Components (weight x the example's own scale):\n");
    let mut body = String::new();
    let mut calls = String::new();
    let mut used: Vec<String> = Vec::new();
    for (k, g) in genes.iter().enumerate() {
        let Some(c) = lib.iter().find(|c| c.id == g.id) else {
            bail!(
                "the genome names `{}`, which the knowledge no longer holds",
                g.id
            );
        };
        let mut code = c.code.clone();
        if let Some((at, f)) = g.tweak
            && let Some(&(s, e)) = float_literals(&code).get(at)
        {
            let v: f64 = code[s..e].parse().unwrap_or(1.0);
            code.replace_range(s..e, &format!("{:?}", v * f));
        }
        let prefix = format!("c{k}_");
        out.push_str(&format!(
            "// - {} (weight {:?}, from {}): {}\n",
            c.names
                .iter()
                .map(|n| format!("`{n}`"))
                .collect::<Vec<_>>()
                .join(", "),
            g.weight,
            c.id,
            c.why
        ));
        body.push_str(&prefix_functions(&code, &prefix));
        body.push_str("\n\n");
        calls.push_str(&format!("    let m{k} = {prefix}reward(s);\n"));
        for name in &c.names {
            let mut key = name.clone();
            let mut n = 2;
            while used.contains(&key) {
                key = format!("{name}_{n}");
                n += 1;
            }
            calls.push_str(&format!(
                "    out[{key:?}] = {:?} * m{k}[{name:?}];\n",
                g.weight
            ));
            used.push(key);
        }
    }
    out.push_str(&body);
    out.push_str(&format!(
        "fn reward(s) {{\n    let out = #{{}};\n{calls}    out\n}}\n"
    ));
    Ok(out)
}

/// The genes a program was composed of, from its recorded genome.
fn genes_of(genome: Option<&serde_json::Value>) -> Option<Vec<Gene>> {
    serde_json::from_value(genome?.clone()).ok()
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
mod tests {
    use super::*;

    #[test]
    fn literals_and_renames() {
        let code = "fn near(s) { 0.5 }\nfn reward(s) { // 9.0\n  let x = near(s) * 2.0 + s.near(1) + v2;\n  #{ a: x } }";
        let lits: Vec<&str> = float_literals(code)
            .iter()
            .map(|(a, b)| &code[*a..*b])
            .collect();
        assert_eq!(lits, ["0.5", "2.0"]);
        let renamed = prefix_functions(code, "c1_");
        assert!(renamed.contains("fn c1_near(s)") && renamed.contains("fn c1_reward(s)"));
        assert!(renamed.contains("c1_near(s) * 2.0") && renamed.contains("s.near(1)"));
    }

    /// A retrieved chunk holding `code`.
    fn chunk(id: &str, heading: &str, code: &str) -> Knowledge {
        Knowledge {
            id: id.into(),
            heading: heading.into(),
            text: format!("Why.\n```rhai\n{code}\n```\n"),
        }
    }

    /// A closing term and a capture bonus, as retrieved.
    fn closing_and_capture() -> [Knowledge; 2] {
        [
            chunk(
                "t/closing",
                "Distance closing",
                "fn reward(s) { let out = []; for i in 0..s.n_pursuers { out.push(5.0 * s.closing(i, 0)); } #{ distance: out } }",
            ),
            chunk(
                "t/capture",
                "Capture bonus",
                "fn reward(s) { #{ capture: 250.0 * s.captures_now } }",
            ),
        ]
    }

    /// Component `id` at weight 1.
    fn gene(id: &str) -> Gene {
        Gene {
            id: id.into(),
            weight: 1.0,
            tweak: None,
        }
    }

    fn parent(genes: &[Gene], lib: &[Component], success: f64, shares: &[(&str, f64)]) -> Parent {
        let components = shares
            .iter()
            .map(|&(name, share)| crate::run_dir::evolve::ComponentStats {
                name: name.into(),
                samples: vec![],
                max: 1.0,
                mean: 1.0,
                min: 1.0,
                sparsity: 0.5,
                share,
                relative_std: 0.5,
            })
            .collect();
        Parent {
            label: "iter-00/cand-0".into(),
            source: compose(lib, genes, &[]).unwrap(),
            genome: Some(serde_json::to_value(genes).unwrap()),
            eval: corral_trainer::sim::eval::EvalResult {
                trials: 100,
                successes: (100.0 * success) as usize,
                success_rate: success,
                success_ci: [success, success],
                mean_capture_steps: 30.0,
                capture_steps_ci: [30.0, 30.0],
                seed: 0,
                contacts_per_trial: 0.0,
                bunched_share: 0.0,
            },
            analysis: crate::run_dir::evolve::Analysis {
                components,
                ..Default::default()
            },
        }
    }

    #[test]
    fn under_a_target_choice_no_term_pays_a_pursuer_for_closing() {
        let sc = corral_trainer::scenario_file::load("4v2", Some(corral_core::EvaderKind::Greedy))
            .unwrap()
            .scenario;
        let d = Offline::new(&sc, BasePolicy::TargetChoice).unwrap();
        let [closing, bonus] = closing_and_capture();
        let time = chunk("t/time", "Time penalty", "fn reward(s) { #{ time: -0.1 } }");
        let pair = chunk(
            "t/pair",
            "Balanced pair assignment",
            "fn reward(s) { let out = []; for i in 0..s.n_pursuers { out.push(-s.distance(i, i % 2)); } #{ pair: out } }",
        );
        let lib = d.library(&[closing, bonus, time, pair]);
        let ids: Vec<&str> = lib.iter().map(|c| c.id.as_str()).collect();
        assert_eq!(ids, ["t/capture", "t/time"]);
        let (genes, note) = d.first_generation(&lib, 0);
        assert_eq!(genes, [gene("t/capture"), gene("t/time")], "{note}");
        // A time cost holding most of the reward is not halved for
        // outweighing a closing term there is none of, and no edit brings
        // one in.
        let p = parent(&genes, &lib, 0.9, &[("capture", 0.3), ("time", 0.7)]);
        let props = d.proposals(&lib, &genes, &p, std::slice::from_ref(&genes));
        assert!(
            props.iter().all(|(_, why)| !why.contains("outweigh")),
            "{props:?}"
        );
        let mut rng = Rng::new(5);
        for _ in 0..50 {
            let (g, _) = d.random_edit(&lib, &genes, &mut rng);
            assert!(
                g.iter().all(|x| x.id != "t/closing" && x.id != "t/pair"),
                "{g:?}"
            );
        }
        // Without retrieval, or where it gave only terms for closing: the
        // basic capture bonus and time cost.
        for knowledge in [vec![], vec![closing_and_capture()[0].clone()]] {
            let basic = d.library(&knowledge);
            let ids: Vec<&str> = basic.iter().map(|c| c.id.as_str()).collect();
            assert_eq!(ids, ["basic/capture", "basic/time"]);
        }
        let only_capture = d.library(&[closing_and_capture()[1].clone()]);
        let ids: Vec<&str> = only_capture.iter().map(|c| c.id.as_str()).collect();
        assert_eq!(ids, ["t/capture", "basic/time"]);
        // The command-giving actor still starts from the closing term.
        let command = Offline::new(&sc, BasePolicy::None).unwrap();
        let lib = command.library(&closing_and_capture());
        let (genes, _) = command.first_generation(&lib, 0);
        assert_eq!(genes, [gene("t/closing"), gene("t/capture")]);
    }

    #[test]
    fn a_capture_bonus_that_drowns_the_dense_terms_is_shrunk_or_dropped() {
        let sc =
            corral_trainer::scenario_file::load("4v2", Some(corral_core::EvaderKind::Nonlinear))
                .unwrap()
                .scenario;
        let d = Offline::new(&sc, BasePolicy::None).unwrap();
        let closing = chunk(
            "t/closing",
            "Distance closing",
            "fn reward(s) { let out = []; for i in 0..s.n_pursuers { out.push(5.0 * s.closing(i, 0)); } #{ distance: out } }",
        );
        let bonus = chunk(
            "t/capture",
            "Capture bonus",
            "fn reward(s) { #{ capture: 250.0 * s.captures_now } }",
        );
        let lib = d.library(&[closing.clone(), bonus.clone()]);
        let (genes, _) = d.first_generation(&lib, 0);
        assert_eq!(genes.len(), 2);
        let tried = vec![genes.clone()];

        // 95% of the magnitude and a low capture rate: shrink to a tenth, or
        // drop; never double.
        let p = parent(&genes, &lib, 0.6, &[("capture", 0.95), ("distance", 0.05)]);
        let props = d.proposals(&lib, &genes, &p, &tried);
        let capture = |g: &[Gene]| g.iter().find(|x| x.id == "t/capture").map(|x| x.weight);
        let f = capture(&props[0].0).unwrap();
        assert!((f - 0.05 / (9.0 * 0.95)).abs() < 1e-12, "{f}");
        assert!(props[0].1.contains("drowns"), "{}", props[0].1);
        assert_eq!(capture(&props[1].0), None);
        assert!(props[1].0.iter().any(|g| g.id == "t/closing"));
        assert!(!props.iter().any(|(_, why)| why.contains("x2")));

        // Once dropped, a low capture rate does not bring it back.
        let dropped = props[1].0.clone();
        let p = parent(&dropped, &lib, 0.6, &[("distance", 1.0)]);
        let props = d.proposals(&lib, &dropped, &p, &tried);
        assert!(props.iter().all(|(g, _)| capture(g).is_none()));
        // Nor is a lone component halved for dominating.
        assert!(
            !props.iter().any(|(_, why)| why.contains("dominates")),
            "{props:?}"
        );

        // Three quarters is still too much.
        let p = parent(&genes, &lib, 0.99, &[("capture", 0.75), ("distance", 0.25)]);
        let props = d.proposals(&lib, &genes, &p, &tried);
        assert!(props[0].1.contains("drowns"), "{}", props[0].1);

        // With a time penalty that would outweigh the closing term once the
        // bonus is gone, dropping both is offered too; without the bonus, the
        // penalty is halved.
        let lib = d.library(&[
            closing,
            bonus,
            chunk("t/time", "Time penalty", "fn reward(s) { #{ time: -0.1 } }"),
        ]);
        let three = vec![gene("t/closing"), gene("t/capture"), gene("t/time")];
        let p = parent(
            &three,
            &lib,
            0.6,
            &[("capture", 0.95), ("distance", 0.02), ("time", 0.03)],
        );
        let props = d.proposals(&lib, &three, &p, &tried);
        assert_eq!(props[2].0, vec![gene("t/closing")], "{props:?}");
        let two = vec![gene("t/closing"), gene("t/time")];
        let p = parent(&two, &lib, 0.6, &[("distance", 0.4), ("time", 0.6)]);
        let props = d.proposals(&lib, &two, &p, &tried);
        let time = props[0].0.iter().find(|g| g.id == "t/time").unwrap();
        assert_eq!(time.weight, 0.5, "{props:?}");

        // A bonus holding under half the magnitude is doubled when captures
        // are rare.
        let p = parent(&genes, &lib, 0.6, &[("capture", 0.45), ("distance", 0.55)]);
        let props = d.proposals(&lib, &genes, &p, &tried);
        assert_eq!(capture(&props[0].0), Some(2.0));
    }

    #[test]
    fn a_revision_drops_what_the_review_blames_and_does_not_repeat_itself() {
        use crate::run_dir::evolve::{Review, ReviewStep, StepVerdict};
        let [closing, capture] = closing_and_capture();
        let knowledge = [
            closing,
            capture,
            chunk(
                "t/spacing",
                "Even spacing",
                "fn reward(s) { #{ spacing: 0.1 * s.closing(0, 0) } }",
            ),
        ];
        let sc = corral_trainer::scenario_file::load("3v1", None)
            .unwrap()
            .scenario;
        let d = Offline::new(&sc, BasePolicy::None).unwrap();
        let lib = d.library(&knowledge);
        let review = Review {
            reviewer: "offline".into(),
            passed: false,
            steps: vec![StepVerdict {
                step: ReviewStep::Task,
                passed: false,
                notes: vec!["hovering pays more than catching.".into()],
                blamed: vec!["spacing".into(), "capture".into()],
            }],
            incentive: None,
            reply: None,
            unreadable: None,
        };
        let genes = vec![gene("t/closing"), gene("t/capture"), gene("t/spacing")];
        let mut rng = Rng::new(1);
        // The blamed formation term goes; the capture bonus stays.
        let (out, note) = d.revise(&lib, &genes, &review, &[], &mut rng);
        assert_eq!(out, vec![gene("t/closing"), gene("t/capture")]);
        assert!(
            note.contains("`t/spacing`") && note.contains("step 3 (the task)"),
            "{note}"
        );
        // Once that revision has been tried, the next one differs.
        let (again, note) = d.revise(&lib, &genes, &review, std::slice::from_ref(&out), &mut rng);
        assert_ne!(again, out, "{note}");
        assert!(note.contains("tried already"), "{note}");
    }

    #[test]
    fn formation_goes_with_the_bonus_and_several_evaders_get_an_assignment_term() {
        let [closing, capture] = closing_and_capture();
        let knowledge = [
            closing,
            capture,
            chunk(
                "t/surround",
                "Surround term",
                "fn reward(s) { #{ surround: 0.1 * s.closing(0, 0) } }",
            ),
            chunk(
                "t/assign",
                "Balanced pair assignment",
                "fn reward(s) { let out = []; for i in 0..s.n_pursuers { out.push(2.0 * s.closing(i, 0)); } #{ assigned: out } }",
            ),
        ];
        let ids = |g: &[Gene]| g.iter().map(|x| x.id.clone()).collect::<Vec<_>>();
        let load = |name: &str| {
            corral_trainer::scenario_file::load(name, Some(corral_core::EvaderKind::Greedy))
                .unwrap()
                .scenario
        };
        for (name, evaders) in [("3v1", 1), ("4v2", 2)] {
            let d = Offline::new(&load(name), BasePolicy::None).unwrap();
            let lib = d.library(&knowledge);
            assert_eq!(lib.len(), 4, "{name}");
            let genes = vec![gene("t/closing"), gene("t/capture"), gene("t/surround")];
            let tried = vec![genes.clone()];
            let p = parent(
                &genes,
                &lib,
                0.99,
                &[("capture", 0.9), ("distance", 0.05), ("surround", 0.05)],
            );
            let props = d.proposals(&lib, &genes, &p, &tried);
            // The drowning bonus is dropped together with the formation term.
            let dropped = props
                .iter()
                .find(|(_, why)| why.starts_with("component removed"))
                .unwrap();
            assert_eq!(ids(&dropped.0), ["t/closing"], "{name}");
            assert!(dropped.1.contains("formation"), "{}", dropped.1);
            // Without a bonus no formation term is proposed, even when slow
            // or bunched.
            let closing = vec![gene("t/closing")];
            let mut p = parent(&closing, &lib, 0.99, &[("distance", 1.0)]);
            p.eval.bunched_share = 0.5;
            let props = d.proposals(&lib, &closing, &p, &tried);
            assert!(
                props
                    .iter()
                    .all(|(g, _)| !ids(g).contains(&"t/surround".to_string())),
                "{name}: {props:?}"
            );
            // With two evaders the assignment term replaces the closing one.
            let assigned: Vec<_> = props
                .iter()
                .filter(|(g, _)| ids(g).contains(&"t/assign".to_string()))
                .collect();
            if evaders == 1 {
                assert!(assigned.is_empty(), "{assigned:?}");
            } else {
                assert_eq!(ids(&assigned[0].0), ["t/assign"]);
                assert!(assigned[0].1.contains("2 evaders"), "{}", assigned[0].1);
            }
        }
    }

    #[test]
    fn kinds_from_names() {
        assert_eq!(
            kind_of("Capture bonus with a finisher share capture"),
            Kind::Capture
        );
        assert_eq!(kind_of("Eq. 10 surround term surround"), Kind::Formation);
        assert_eq!(
            kind_of("Distance closing per pursuer distance"),
            Kind::Closing
        );
        assert_eq!(
            kind_of("Time, timeout and idling penalties time"),
            Kind::Time
        );
    }
}
