//! The edits the feedback suggests, one function per kind of feedback, in
//! the order [`Offline::proposals`] tries them: the most pressing first.

use super::Offline;
use super::genes::{BONUS_SHARE, Component, Gene, Kind};
use crate::run_dir::evolve::{Analysis, Parent};
use corral_trainer::sim::eval::EvalResult;

/// A suggested genome (`None` where the edit does not apply) and why.
type Proposal = (Option<Vec<Gene>>, String);

/// The genome being edited, read through the components it is built from:
/// what every rule asks of it.
struct Genome<'a> {
    lib: &'a [Component],
    genes: &'a [Gene],
}

impl Genome<'_> {
    fn component(&self, id: &str) -> Option<&Component> {
        self.lib.iter().find(|c| c.id == id)
    }

    /// What a gene's component is for (`Other` for one the library lacks).
    fn kind(&self, g: &Gene) -> Kind {
        self.component(&g.id).map_or(Kind::Other, |c| c.kind)
    }

    fn has(&self, k: Kind) -> bool {
        self.genes.iter().any(|g| self.kind(g) == k)
    }

    /// Whether gene `g`'s component returns the component named `name`.
    fn holds(&self, g: &Gene, name: &str) -> bool {
        self.component(&g.id)
            .is_some_and(|x| x.names.iter().any(|n| n == name))
    }

    /// The genome with the first component of kind `k` it lacks.
    fn add(&self, k: Kind) -> Option<Vec<Gene>> {
        let c = self
            .lib
            .iter()
            .find(|c| c.kind == k && !self.genes.iter().any(|g| g.id == c.id))?;
        let mut v = self.genes.to_vec();
        v.push(Gene {
            id: c.id.clone(),
            weight: 1.0,
            tweak: None,
        });
        Some(v)
    }

    /// The genome with its first gene of kind `k` weighted `f` times.
    fn scale(&self, k: Kind, f: f64) -> Option<Vec<Gene>> {
        let mut v = self.genes.to_vec();
        let g = v.iter_mut().find(|g| self.kind(g) == k)?;
        g.weight *= f;
        Some(v)
    }

    /// The genome without its genes of the kinds `drop` picks.
    fn without(&self, drop: impl Fn(Kind) -> bool) -> Vec<Gene> {
        self.genes
            .iter()
            .filter(|g| !drop(self.kind(g)))
            .cloned()
            .collect()
    }

    /// A kind's share of the reward's magnitude (all its genes' names).
    fn share(&self, a: &Analysis, k: Kind) -> f64 {
        a.components
            .iter()
            .filter(|c| {
                self.genes
                    .iter()
                    .any(|g| self.kind(g) == k && self.holds(g, &c.name))
            })
            .map(|c| c.share)
            .sum()
    }
}

impl Offline {
    /// Edits of `genes` suggested by the feedback, most pressing first.
    pub(super) fn proposals(
        &self,
        lib: &[Component],
        genes: &[Gene],
        parent: &Parent,
        tried: &[Vec<Gene>],
    ) -> Vec<(Vec<Gene>, String)> {
        let g = Genome { lib, genes };
        let (e, a) = (&parent.eval, &parent.analysis);
        let capture_share = g.share(a, Kind::Capture);
        // The knowledge: keep time penalties below the closing term (where
        // there is one).
        let time_outweighs = !self.team_only
            && g.has(Kind::Time)
            && g.share(a, Kind::Time) >= g.share(a, Kind::Closing);
        // A bonus this run dropped on purpose is not added back.
        let had_capture = tried.iter().flatten().any(|x| g.kind(x) == Kind::Capture);
        let mut out = if capture_share > BONUS_SHARE {
            drowning_bonus(&g, capture_share, time_outweighs)
        } else {
            time_outweighs
                .then(|| outweighing_time(&g))
                .into_iter()
                .collect()
        };
        out.extend(self.assignment(&g));
        out.extend(low_capture(&g, e, capture_share, had_capture));
        out.extend(dominant_or_constant(&g, a));
        out.extend(bunching(&g, e));
        out.extend(collisions(&g, e));
        out.extend(slow_captures(&g, e));
        out.into_iter()
            .filter_map(|(g, why)| g.filter(|g| g != genes).map(|g| (g, why)))
            .collect()
    }

    /// With several evaders, closing on the nearest one is greedy pursuit's
    /// own assignment, which sends every pursuer after the same evader; an
    /// assignment term splits the team instead.
    fn assignment(&self, g: &Genome<'_>) -> Option<Proposal> {
        if self.evaders <= 1 || g.has(Kind::Assignment) {
            return None;
        }
        let c = g.lib.iter().find(|c| c.kind == Kind::Assignment)?;
        let mut v = g.without(|k| k == Kind::Closing);
        v.push(Gene {
            id: c.id.clone(),
            weight: 1.0,
            tweak: None,
        });
        Some((
            Some(v),
            format!(
                "new component: `{}` in place of the closing term, {} evaders and closing on the nearest sends every pursuer after the same one",
                c.title, self.evaders
            ),
        ))
    }
}

/// A capture bonus holding most of the reward's magnitude: shrink it to a
/// tenth of the magnitude, or drop it.
///
/// Such a bonus drowns the dense terms once the learner scales returns by
/// their spread. Measured in 4v2 with a closing term: a bonus of 250 gave
/// 58% success, 2.5 gave 90%, none 99% (knowledge/docs/failure-modes.md).
fn drowning_bonus(g: &Genome<'_>, capture_share: f64, time_outweighs: bool) -> Vec<Proposal> {
    let f = (1.0 - capture_share) / (9.0 * capture_share);
    let why = format!(
        "it holds {:.0}% of the reward's magnitude and drowns the dense terms",
        100.0 * capture_share
    );
    let mut out = vec![(
        g.scale(Kind::Capture, f),
        format!("weight adjustment: capture bonus x{f:.4} to a tenth of the magnitude, {why}"),
    )];
    // A formation term pays while the evader is free, so once no bonus
    // outweighs it, it pays hovering: it goes with the bonus. Measured with
    // plain MADDPG (3v1 greedy, seed 0: the closing term alone closed 44% of
    // the gap); under the residual learner it made all four candidates
    // worse (results/README.md, "The designer's edits, measured").
    let without = g.without(|k| matches!(k, Kind::Capture | Kind::Formation));
    if !without.is_empty() {
        let what = if g.has(Kind::Formation) {
            "the capture bonus and the formation terms"
        } else {
            "the capture bonus"
        };
        out.push((Some(without), format!("component removed: {what}, {why}")));
    }
    // Without the bonus the time penalties would outweigh the closing term,
    // so they can go with it.
    let dense = g.without(|k| matches!(k, Kind::Capture | Kind::Time));
    if time_outweighs && !dense.is_empty() {
        out.push((
            Some(dense),
            format!(
                "component removed: the capture bonus and the time penalties, {why}, and without it the penalties would outweigh the closing term"
            ),
        ));
    }
    out
}

/// Time penalties outweighing the closing term (the bonus not drowning
/// it): halve them.
fn outweighing_time(g: &Genome<'_>) -> Proposal {
    (
        g.scale(Kind::Time, 0.5),
        "weight adjustment: time penalties x0.5, they outweigh the closing term".into(),
    )
}

/// A low capture rate: a bigger bonus (unless it already drowns the dense
/// terms), or one where there is none and the run has not dropped one.
fn low_capture(
    g: &Genome<'_>,
    e: &EvalResult,
    capture_share: f64,
    had_capture: bool,
) -> Option<Proposal> {
    let low = e.success_rate < 0.95;
    let why = format!("capture rate {:.1}% is low", 100.0 * e.success_rate);
    if low && g.has(Kind::Capture) {
        (capture_share <= BONUS_SHARE).then(|| {
            (
                g.scale(Kind::Capture, 2.0),
                format!("weight adjustment: capture bonus x2, {why}"),
            )
        })
    } else if low && !had_capture {
        Some((
            g.add(Kind::Capture),
            format!("new component: a capture bonus, {why}"),
        ))
    } else {
        None
    }
}

/// Per component the analyzer reports: halve one that dominates (not the
/// bonus), remove one that never changes. Neither applies to the only
/// component: halving it changes nothing, as the learner scales rewards.
fn dominant_or_constant(g: &Genome<'_>, a: &Analysis) -> Vec<Proposal> {
    let mut out = Vec::new();
    for c in &a.components {
        let Some(pos) = g.genes.iter().position(|x| g.holds(x, &c.name)) else {
            continue;
        };
        let several = g.genes.len() > 1;
        if c.share > crate::analyzer::DOMINANT && g.kind(&g.genes[pos]) != Kind::Capture && several
        {
            let mut v = g.genes.to_vec();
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
        if c.relative_std < crate::analyzer::CONSTANT && c.sparsity > 0.99 && several {
            let mut v = g.genes.to_vec();
            v.remove(pos);
            out.push((
                Some(v),
                format!("component removed: `{}` never changes", c.name),
            ));
        }
    }
    out
}

/// Pursuers bunched together: more formation term. Never one without a
/// bonus (see [`drowning_bonus`]).
fn bunching(g: &Genome<'_>, e: &EvalResult) -> Option<Proposal> {
    let bunched = e.bunched_share > 0.25 && g.has(Kind::Capture);
    bunched.then(|| {
        let why = format!(
            "pursuers bunched at {:.0}% of steps",
            100.0 * e.bunched_share
        );
        strengthen(g, Kind::Formation, 1.5, "formation term", &why)
    })
}

/// Teammates colliding: more collision penalty.
fn collisions(g: &Genome<'_>, e: &EvalResult) -> Option<Proposal> {
    (e.contacts_per_trial > 0.5).then(|| {
        let why = format!("{:.1} teammate contacts per trial", e.contacts_per_trial);
        strengthen(g, Kind::Collision, 2.0, "collision penalty", &why)
    })
}

/// The term of kind `k` (named `term`) weighted `factor` times more, or
/// added when the genome has none, `why` in its note.
fn strengthen(g: &Genome<'_>, k: Kind, factor: f64, term: &str, why: &str) -> Proposal {
    if g.has(k) {
        (
            g.scale(k, factor),
            format!("weight adjustment: {term} x{factor}, {why}"),
        )
    } else {
        (g.add(k), format!("new component: a {term}, {why}"))
    }
}

/// Always on offer, last: what speeds up captures (a formation term beside
/// a bonus, a time penalty, a stronger closing term).
fn slow_captures(g: &Genome<'_>, e: &EvalResult) -> Vec<Proposal> {
    let slow = format!(
        "mean capture steps {:.2}: capture sooner",
        e.mean_capture_steps
    );
    let mut out = Vec::new();
    if g.has(Kind::Capture) && !g.has(Kind::Formation) {
        out.push((
            g.add(Kind::Formation),
            format!("new component: a formation term, {slow}"),
        ));
    }
    if !g.has(Kind::Time) {
        out.push((
            g.add(Kind::Time),
            format!("new component: a time penalty, {slow}"),
        ));
    }
    out.push((
        g.scale(Kind::Closing, 1.5),
        format!("weight adjustment: closing term x1.5, {slow}"),
    ));
    out
}
