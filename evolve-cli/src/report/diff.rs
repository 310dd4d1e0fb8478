//! What changed between a reward program and the one it was made from: a
//! line diff, and the change named as the paper names the designer's edits
//! (weight adjustment, component adjustment, new component, removal).

/// One line of a diff.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Line<'a> {
    /// In both.
    Same(&'a str),
    /// Only in the old program.
    Removed(&'a str),
    /// Only in the new program.
    Added(&'a str),
}

/// The longest-common-subsequence line diff of `old` and `new`.
#[must_use]
pub fn lines<'a>(old: &'a str, new: &'a str) -> Vec<Line<'a>> {
    let a: Vec<&str> = old.lines().collect();
    let b: Vec<&str> = new.lines().collect();
    // lcs[i][j]: the common subsequence length of a[i..] and b[j..].
    let mut lcs = vec![vec![0u32; b.len() + 1]; a.len() + 1];
    for i in (0..a.len()).rev() {
        for j in (0..b.len()).rev() {
            lcs[i][j] = if a[i] == b[j] {
                lcs[i + 1][j + 1] + 1
            } else {
                lcs[i + 1][j].max(lcs[i][j + 1])
            };
        }
    }
    let (mut i, mut j) = (0, 0);
    let mut out = Vec::with_capacity(a.len().max(b.len()));
    while i < a.len() || j < b.len() {
        if i < a.len() && j < b.len() && a[i] == b[j] {
            out.push(Line::Same(a[i]));
            (i, j) = (i + 1, j + 1);
        } else if j < b.len() && (i == a.len() || lcs[i][j + 1] >= lcs[i + 1][j]) {
            out.push(Line::Added(b[j]));
            j += 1;
        } else {
            out.push(Line::Removed(a[i]));
            i += 1;
        }
    }
    out
}

/// The code of a line: without its `//` comment, trimmed.
fn code(line: &str) -> &str {
    line.split("//").next().unwrap_or("").trim()
}

/// The line with every number replaced, so lines that differ only in
/// constants compare equal.
fn shape(line: &str) -> String {
    let mut out = String::with_capacity(line.len());
    let mut in_number = false;
    let mut prev = ' ';
    for ch in line.chars() {
        let starts = ch.is_ascii_digit() && !(prev.is_alphanumeric() || prev == '_');
        if starts || (in_number && (ch.is_ascii_digit() || ch == '.' || ch == 'e')) {
            if !in_number {
                out.push('#');
            }
            in_number = true;
        } else {
            in_number = false;
            out.push(ch);
        }
        prev = ch;
    }
    out
}

/// How the new program differs from the old, in the paper's words; empty
/// when the code is the same (comments aside). `old_names` and `new_names`
/// are the programs' component names.
#[must_use]
pub fn classify(diff: &[Line<'_>], old_names: &[String], new_names: &[String]) -> Vec<String> {
    let added: Vec<&String> = new_names
        .iter()
        .filter(|n| !old_names.contains(n))
        .collect();
    let removed: Vec<&String> = old_names
        .iter()
        .filter(|n| !new_names.contains(n))
        .collect();
    let mut labels = Vec::new();
    if !added.is_empty() {
        labels.push(format!("new component: {}", join(&added)));
    }
    if !removed.is_empty() {
        labels.push(format!("removal: {}", join(&removed)));
    }
    let about_moved = |l: &str| added.iter().chain(&removed).any(|n| l.contains(n.as_str()));
    let (mut weights, mut structure) = (false, false);
    // Each run of changed lines (a hunk), comment-only changes left out.
    let mut hunk: (Vec<&str>, Vec<&str>) = (Vec::new(), Vec::new());
    let mut judge = |h: &mut (Vec<&str>, Vec<&str>)| {
        let (del, ins) = (std::mem::take(&mut h.0), std::mem::take(&mut h.1));
        if del.is_empty() && ins.is_empty() {
            return;
        }
        if del.iter().chain(&ins).all(|l| about_moved(l)) {
            return;
        }
        let same_shape =
            del.len() == ins.len() && del.iter().zip(&ins).all(|(a, b)| shape(a) == shape(b));
        if same_shape {
            weights = true;
        } else {
            structure = true;
        }
    };
    for l in diff {
        match l {
            Line::Same(_) => judge(&mut hunk),
            Line::Removed(t) if !code(t).is_empty() => hunk.0.push(code(t)),
            Line::Added(t) if !code(t).is_empty() => hunk.1.push(code(t)),
            _ => {}
        }
    }
    judge(&mut hunk);
    if weights {
        labels.push("weight adjustment".into());
    }
    if structure {
        labels.push("component adjustment".into());
    }
    labels
}

fn join(names: &[&String]) -> String {
    names
        .iter()
        .map(|n| format!("`{n}`"))
        .collect::<Vec<_>>()
        .join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(v: &[&str]) -> Vec<String> {
        v.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn the_diff_keeps_common_lines_in_order() {
        let d = lines("a\nb\nc\n", "a\nx\nc\nd\n");
        assert_eq!(
            d,
            [
                Line::Same("a"),
                Line::Added("x"),
                Line::Removed("b"),
                Line::Same("c"),
                Line::Added("d")
            ]
        );
    }

    #[test]
    fn edits_are_named_as_in_the_paper() {
        let ab = names(&["closing", "capture"]);
        let old = "// w\nlet closing = 1.5 * d;\nlet capture = 10.0;\n";
        let weight = "// w changed\nlet closing = 2.25 * d;\nlet capture = 10.0;\n";
        assert_eq!(
            classify(&lines(old, weight), &ab, &ab),
            ["weight adjustment"]
        );
        let adjusted = "let closing = 1.5 * d * d;\nlet capture = 10.0;\n";
        assert_eq!(
            classify(&lines(old, adjusted), &ab, &ab),
            ["component adjustment"]
        );
        let abc = names(&["closing", "capture", "time"]);
        let added = "// w\nlet closing = 1.5 * d;\nlet capture = 10.0;\nlet time = -0.1;\n";
        assert_eq!(
            classify(&lines(old, added), &ab, &abc),
            ["new component: `time`"]
        );
        assert_eq!(classify(&lines(added, old), &abc, &ab), ["removal: `time`"]);
        assert!(
            classify(
                &lines(
                    old,
                    "// only\nlet closing = 1.5 * d;\nlet capture = 10.0;\n"
                ),
                &ab,
                &ab
            )
            .is_empty()
        );
    }

    #[test]
    fn numbers_inside_names_are_not_constants() {
        assert_eq!(shape("let p2 = 0.5 * x1e3;"), "let p2 = # * x1e3;");
    }
}
