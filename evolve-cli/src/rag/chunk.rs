//! Chunking: a document becomes pieces that each hold one idea, so that a
//! retrieved chunk reads on its own in a prompt.
//!
//! Markdown is cut at every heading (outside code fences) and a section
//! longer than [`MAX_CHARS`] is cut again at paragraph boundaries (a fenced
//! block counts as one paragraph), then at line boundaries. Every line of the
//! document lands in exactly one chunk. A chunk's id is
//! `{document}/{slug of its deepest heading}`, with `-2`, `-3` for a repeated
//! heading (or the next free number, should a heading end in one) and `.2`,
//! `.3` for the further parts of a split section, so ids only change when the
//! headings or the section sizes do.
//!
//! A line `<!-- asks: question? | question? -->` lists questions the
//! section answers (doc2query): the indexes read them, the designer is shown
//! the text without them. A line `<!-- related: doc/slug | doc/slug -->`
//! names the sections a reader of this one needs next ("see also"); the
//! ranking lets a strong hit lift the sections it is linked with.

use anyhow::{Result, bail};

/// Longest chunk, in characters. all-MiniLM-L6-v2 reads 256 word pieces;
/// 1100 characters of English technical prose is about 230 of them.
pub const MAX_CHARS: usize = 1100;

/// Largest document the base accepts.
pub const MAX_DOCUMENT_BYTES: usize = 1 << 20;

/// One retrievable piece of a document.
#[derive(Clone, Debug, PartialEq)]
pub struct Chunk {
    /// Stable id, `{document}/{heading slug}`.
    pub id: String,
    /// The document's name (its path in the base, without the extension).
    pub document: String,
    /// Headings from the document's title down to this chunk's section.
    pub heading_path: Vec<String>,
    /// The chunk's lines, as written, without its `asks` and `related` lines.
    pub text: String,
    /// Questions the chunk answers, from its `<!-- asks: .. -->` lines.
    pub questions: Vec<String>,
    /// Ids of related sections, from its `<!-- related: .. -->` lines.
    pub related: Vec<String>,
    /// First line (0-based) and one past the last line in the document.
    pub lines: (usize, usize),
}

impl Chunk {
    /// `Title > Section > Subsection`.
    pub fn heading_line(&self) -> String {
        self.heading_path.join(" > ")
    }
}

/// Lowercase ASCII letters and digits, every other run turned into one `-`.
pub fn slug(heading: &str) -> String {
    let mut out = String::new();
    for c in heading.chars().flat_map(char::to_lowercase) {
        if c.is_ascii_alphanumeric() {
            out.push(c);
        } else if !out.ends_with('-') && !out.is_empty() {
            out.push('-');
        }
    }
    while out.ends_with('-') {
        out.pop();
    }
    out
}

/// Checks that `bytes` is a document the base can hold and returns its text.
pub fn document_text<'a>(name: &str, bytes: &'a [u8]) -> Result<&'a str> {
    if bytes.len() > MAX_DOCUMENT_BYTES {
        bail!(
            "document `{name}` is {} bytes, over the limit of {MAX_DOCUMENT_BYTES}: split it into smaller files",
            bytes.len()
        );
    }
    let Ok(text) = std::str::from_utf8(bytes) else {
        bail!("document `{name}` is not UTF-8 text (a binary file?)");
    };
    if text.contains('\0') {
        bail!("document `{name}` contains NUL bytes (a binary file?)");
    }
    if text.trim().is_empty() {
        bail!("document `{name}` is empty");
    }
    Ok(text)
}

/// The items of a `<!-- {key}: a | b -->` line.
fn meta(key: &str, line: &str) -> Option<Vec<String>> {
    let body = line
        .trim()
        .strip_prefix("<!-- ")?
        .strip_prefix(key)?
        .strip_prefix(':')?
        .strip_suffix("-->")?;
    Some(
        body.split('|')
            .map(|q| q.trim().to_string())
            .filter(|q| !q.is_empty())
            .collect(),
    )
}

/// Whether `line` is index metadata (`asks` or `related`), not shown text.
fn is_meta(line: &str) -> bool {
    meta("asks", line).is_some() || meta("related", line).is_some()
}

/// `# Heading` -> (level, "Heading").
fn heading(line: &str) -> Option<(usize, &str)> {
    let level = line.bytes().take_while(|&b| b == b'#').count();
    let rest = &line[level..];
    (1..=6).contains(&level).then_some(())?;
    let title = rest.strip_prefix(' ')?.trim().trim_end_matches('#').trim();
    (!title.is_empty()).then_some((level, title))
}

fn is_fence(line: &str) -> bool {
    let t = line.trim_start();
    t.starts_with("```") || t.starts_with("~~~")
}

/// A section: its heading path and its lines `[start, end)`.
struct Section {
    path: Vec<String>,
    start: usize,
    end: usize,
}

fn sections(lines: &[&str]) -> Vec<Section> {
    let mut out = Vec::new();
    let mut stack: Vec<(usize, String)> = Vec::new();
    let mut start = 0;
    let mut in_fence = false;
    for (i, line) in lines.iter().enumerate() {
        if is_fence(line) {
            in_fence = !in_fence;
            continue;
        }
        let Some((level, title)) = heading(line).filter(|_| !in_fence) else {
            continue;
        };
        if i > start {
            out.push(Section {
                path: stack.iter().map(|(_, t)| t.clone()).collect(),
                start,
                end: i,
            });
        }
        stack.retain(|(l, _)| *l < level);
        stack.push((level, title.to_string()));
        start = i;
    }
    if lines.len() > start {
        out.push(Section {
            path: stack.iter().map(|(_, t)| t.clone()).collect(),
            start,
            end: lines.len(),
        });
    }
    out
}

/// Paragraphs of `lines[start..end]` as line ranges: blank lines end a
/// paragraph (and stay with it), fenced blocks are never cut.
fn paragraphs(lines: &[&str], start: usize, end: usize) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut from = start;
    let mut in_fence = false;
    for i in start..end {
        if is_fence(lines[i]) {
            in_fence = !in_fence;
        }
        let blank = lines[i].trim().is_empty();
        let next_blank = lines.get(i + 1).is_none_or(|l| l.trim().is_empty());
        if i + 1 == end || !in_fence && blank && !next_blank {
            out.push((from, i + 1));
            from = i + 1;
        }
    }
    out
}

/// Characters of the lines shown to a reader (metadata lines do not count).
fn chars(lines: &[&str], (a, b): (usize, usize)) -> usize {
    lines[a..b]
        .iter()
        .filter(|l| !is_meta(l))
        .map(|l| l.chars().count() + 1)
        .sum()
}

/// Packs line ranges into pieces of at most [`MAX_CHARS`] where possible: a
/// single range that is too long is cut at line boundaries (a single line
/// longer than the bound stays whole).
fn pack(lines: &[&str], ranges: Vec<(usize, usize)>) -> Vec<(usize, usize)> {
    let mut out: Vec<(usize, usize)> = Vec::new();
    let mut open: Option<(usize, usize)> = None;
    let units = ranges.into_iter().flat_map(|r| {
        if chars(lines, r) <= MAX_CHARS {
            vec![r]
        } else {
            (r.0..r.1).map(|i| (i, i + 1)).collect()
        }
    });
    for u in units {
        open = match open {
            Some(o) if chars(lines, (o.0, u.1)) <= MAX_CHARS => Some((o.0, u.1)),
            Some(o) => {
                out.push(o);
                Some(u)
            }
            None => Some(u),
        };
    }
    out.extend(open);
    out
}

/// Cuts `text` (a document named `document`) into chunks. Text without
/// headings is cut at paragraphs and gets the slug `text`.
pub fn chunk(document: &str, text: &str) -> Vec<Chunk> {
    let lines: Vec<&str> = text.lines().collect();
    let mut out = Vec::new();
    let mut seen: std::collections::HashMap<String, usize> = Default::default();
    let mut taken = std::collections::HashSet::new();
    for section in sections(&lines) {
        let base = section
            .path
            .last()
            .map(|h| slug(h))
            .filter(|s| !s.is_empty())
            .unwrap_or_else(|| "text".to_string());
        // A heading `X 2` slugs to what a second `X` would be numbered, so
        // the number goes up until the id is free.
        let count = seen.entry(base.clone()).or_insert(0);
        let id = loop {
            *count += 1;
            let id = match *count {
                1 => format!("{document}/{base}"),
                k => format!("{document}/{base}-{k}"),
            };
            if taken.insert(id.clone()) {
                break id;
            }
        };
        let parts = pack(&lines, paragraphs(&lines, section.start, section.end));
        for (k, (a, b)) in parts.into_iter().enumerate() {
            let shown: Vec<&str> = lines[a..b]
                .iter()
                .copied()
                .filter(|l| !is_meta(l))
                .collect();
            let items = |key| {
                lines[a..b]
                    .iter()
                    .filter_map(move |l| meta(key, l))
                    .flatten()
            };
            out.push(Chunk {
                questions: items("asks").collect(),
                related: items("related").collect(),
                id: match k {
                    0 => id.clone(),
                    k => format!("{id}.{}", k + 1),
                },
                document: document.to_string(),
                heading_path: section.path.clone(),
                text: shown.join("\n").trim_end().to_string(),
                lines: (a, b),
            });
        }
    }
    // A section of blank lines only would make an empty chunk: fold it into
    // the one before so that every line still belongs to a chunk.
    let mut merged: Vec<Chunk> = Vec::with_capacity(out.len());
    for c in out {
        match merged.last_mut() {
            Some(prev) if c.text.trim().is_empty() => prev.lines.1 = c.lines.1,
            _ => merged.push(c),
        }
    }
    merged
}

#[cfg(test)]
mod tests {
    use super::*;

    const DOC: &str = "# Guide\n<!-- asks: what is this? | why? -->\n\nIntro text.\n\n## Pure pursuit\n<!-- related: geo/leading-the-target | other/x -->\n\nHead straight at the evader.\n\n```rhai\n# not a heading\n```\n\n### Leading the target\n\nAim ahead.\n\n## Pure pursuit\n\nAgain.\n";

    #[test]
    fn headings_give_ids_and_paths() {
        let c = chunk("geo", DOC);
        let ids: Vec<&str> = c.iter().map(|c| c.id.as_str()).collect();
        assert_eq!(
            ids,
            [
                "geo/guide",
                "geo/pure-pursuit",
                "geo/leading-the-target",
                "geo/pure-pursuit-2"
            ]
        );
        assert_eq!(
            c[2].heading_line(),
            "Guide > Pure pursuit > Leading the target"
        );
        assert!(c[1].text.contains("# not a heading"), "{}", c[1].text);
        assert_eq!(c[0].questions, ["what is this?", "why?"]);
        assert!(!c[0].text.contains("asks"), "{}", c[0].text);
        assert_eq!(c[1].related, ["geo/leading-the-target", "other/x"]);
        assert!(c[0].related.is_empty());
        assert!(!c[1].text.contains("related"), "{}", c[1].text);
    }

    #[test]
    fn every_line_lands_in_exactly_one_chunk() {
        let long_para = "word ".repeat(60);
        let mut doc = String::from("lead-in before any heading\n\n# T\n");
        for s in 0..5 {
            doc.push_str(&format!("\n## Section {s}\n\n"));
            for _ in 0..(s * 3) {
                doc.push_str(&long_para);
                doc.push_str("\n\n");
            }
        }
        doc.push_str(&"x".repeat(3000));
        let n = doc.lines().count();
        let c = chunk("d", &doc);
        let mut next = 0;
        for piece in &c {
            assert_eq!(piece.lines.0, next, "gap or overlap before {}", piece.id);
            next = piece.lines.1;
        }
        assert_eq!(next, n);
        // Only a single line longer than the bound may exceed it.
        for piece in &c {
            let one_line = piece.lines.1 - piece.lines.0 == 1;
            assert!(
                piece.text.chars().count() <= MAX_CHARS || one_line,
                "{}",
                piece.id
            );
        }
        assert_eq!(c[0].id, "d/text");
        assert!(c.iter().any(|p| p.id == "d/section-4.2"));
        // Deterministic.
        assert_eq!(c, chunk("d", &doc));
    }

    #[test]
    fn bad_documents_are_named() {
        let e = document_text("a", b"").unwrap_err().to_string();
        assert!(e.contains("`a` is empty"), "{e}");
        let e = document_text("b", &[0xff, 0xfe, 0])
            .unwrap_err()
            .to_string();
        assert!(e.contains("`b` is not UTF-8"), "{e}");
        let e = document_text("c", b"abc\0def").unwrap_err().to_string();
        assert!(e.contains("NUL"), "{e}");
        let huge = vec![b'a'; MAX_DOCUMENT_BYTES + 1];
        let e = document_text("d", &huge).unwrap_err().to_string();
        assert!(e.contains("over the limit"), "{e}");
    }

    #[test]
    fn a_heading_that_ends_in_a_number_keeps_ids_distinct() {
        let c = chunk("d", "# X\n\na\n\n# X\n\nb\n\n# X 2\n\nc\n");
        let ids: Vec<&str> = c.iter().map(|c| c.id.as_str()).collect();
        assert_eq!(ids, ["d/x", "d/x-2", "d/x-2-2"]);
    }

    /// fuzz/regressions/knowledge/: documents whose chunks shared an id (a
    /// heading `The paper's design #3` beside a fourth `The paper's design`).
    #[test]
    fn inputs_the_fuzzer_found_get_distinct_ids() {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../fuzz/regressions/knowledge");
        let mut replayed = 0;
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            let bytes = std::fs::read(&path).unwrap();
            let text = document_text("fuzz", &bytes).unwrap();
            let mut ids = std::collections::HashSet::new();
            for c in chunk("fuzz", text) {
                assert!(
                    ids.insert(c.id.clone()),
                    "{}: two chunks are {}",
                    path.display(),
                    c.id
                );
            }
            replayed += 1;
        }
        assert!(replayed > 0, "no inputs in {dir}");
    }

    #[test]
    fn slugs() {
        assert_eq!(
            slug("Apollonius circles & dominance (2-D)"),
            "apollonius-circles-dominance-2-d"
        );
        assert_eq!(slug("  --  "), "");
    }
}
