//! The offline designer's genes: the reward components it reads from the
//! knowledge, what each is for, and how a genome is composed into one
//! program.

use anyhow::{Result, bail};
use serde::{Deserialize, Serialize};

/// What a component is for, read from its names and heading.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Kind {
    Closing,
    Capture,
    Formation,
    Time,
    Collision,
    Obstacle,
    Assignment,
    Other,
}

pub(super) fn kind_of(text: &str) -> Kind {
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
pub(super) struct Component {
    pub(super) id: String,
    pub(super) title: String,
    pub(super) why: String,
    pub(super) code: String,
    pub(super) names: Vec<String>,
    pub(super) kind: Kind,
}

/// Without retrieval (`--no-rag`) the designer knows only these.
pub(super) const BASIC: [(&str, &str, &str); 3] = [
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
pub(super) struct Gene {
    pub(super) id: String,
    pub(super) weight: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(super) tweak: Option<(usize, f64)>,
}

/// A capture bonus holding more than this share of the reward's magnitude
/// is shrunk or dropped. Bonuses near half did well in the measurements
/// (94-98% success in 4v2 beside a minus-distance term); from three quarters
/// up they did not.
pub(super) const BONUS_SHARE: f64 = 0.5;

/// The prose of a chunk: its text outside code fences, first sentences.
pub(super) fn prose(text: &str) -> String {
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
pub(super) fn float_literals(code: &str) -> Vec<(usize, usize)> {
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
pub(super) fn prefix_functions(code: &str, prefix: &str) -> String {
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
pub(super) fn compose(lib: &[Component], genes: &[Gene], header: &[String]) -> Result<String> {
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
pub(super) fn genes_of(genome: Option<&serde_json::Value>) -> Option<Vec<Gene>> {
    serde_json::from_value(genome?.clone()).ok()
}
