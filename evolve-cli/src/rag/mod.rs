//! Retrieval of domain knowledge (the paper's Section III-A): the knowledge
//! base's documents are cut into chunks, indexed lexically (BM25, always
//! available) and densely (all-MiniLM-L6-v2 embeddings), and a query returns
//! the top chunks by reciprocal-rank fusion of the two rankings. The
//! embeddings are cached on disk under a key of the documents' content and
//! the model, so only a changed base is embedded again; the shipped
//! documents' chunks come embedded (`knowledge/embeddings.bin`), so a fresh
//! machine embeds only the documents a user adds.

pub mod chunk;
pub mod dense;
pub mod lexical;
pub mod queries;

use anyhow::{Context, Result, bail};
use chunk::Chunk;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Bumped when chunking or the cache layout changes, so old caches miss.
const INDEX_VERSION: u32 = 1;

/// Reciprocal-rank fusion's constant (Cormack et al.'s 60): a chunk's fused
/// score is the sum over rankings of 1 / (60 + rank).
const RRF_K: f32 = 60.0;

/// File extensions read as documents.
const EXTENSIONS: [&str; 3] = ["md", "markdown", "txt"];

/// The knowledge documents shipped with Corral.
pub fn shipped_docs() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../knowledge/docs")
}

/// Each shipped chunk's embedding by the default model, keyed by its text
/// (`scripts/embed-knowledge` remakes it).
pub fn shipped_embeddings() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../knowledge/embeddings.bin")
}

/// Where embeddings are cached: `$CORRAL_CACHE_DIR`, else
/// `$XDG_CACHE_HOME/corral`, else `~/.cache/corral`.
pub fn default_cache_dir() -> PathBuf {
    let env = |k| std::env::var_os(k).map(PathBuf::from);
    env("CORRAL_CACHE_DIR")
        .or_else(|| env("XDG_CACHE_HOME").map(|d| d.join("corral")))
        .or_else(|| env("HOME").map(|d| d.join(".cache/corral")))
        .unwrap_or_else(|| PathBuf::from(".corral-cache"))
}

/// How to rank chunks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// BM25 only.
    Lexical,
    /// Embedding cosine only.
    Dense,
    /// Reciprocal-rank fusion of both.
    Fused,
}

/// What to build the base from.
#[derive(Clone, Debug)]
pub struct Options {
    /// Folders of Markdown or text documents (searched recursively).
    pub dirs: Vec<PathBuf>,
    /// The embedding model's folder; `None` for a lexical-only base.
    pub model: Option<PathBuf>,
    /// Where embeddings are cached.
    pub cache_dir: PathBuf,
    /// Chunk embeddings made before (`write_embeddings`), used where a
    /// chunk's text and the model match; a missing or unreadable table
    /// only means more to embed.
    pub embeddings: Option<PathBuf>,
    /// Documents left out, by name (their path in a folder without the
    /// extension, as chunk ids begin), such as [`PAPER_ANSWERS`].
    pub leave_out: Vec<String>,
}

/// The shipped documents that retell the paper's converged reward programs
/// (the final 3v1 reward with its weights): left out by `--no-paper-answers`,
/// so a table's evolving rows do not partly measure the retrieval of a
/// known answer.
pub const PAPER_ANSWERS: &[&str] = &["paper-rewards"];

impl Default for Options {
    fn default() -> Self {
        Self {
            dirs: vec![shipped_docs()],
            model: Some(dense::default_model_dir()),
            cache_dir: default_cache_dir(),
            embeddings: Some(shipped_embeddings()),
            leave_out: Vec::new(),
        }
    }
}

/// A document that was left out, and why.
#[derive(Clone, Debug)]
pub struct Rejected {
    /// The file.
    pub path: PathBuf,
    /// What is wrong with it.
    pub reason: String,
}

/// How the dense side was obtained.
#[derive(Clone, Debug, PartialEq)]
pub enum Dense {
    /// Loaded from the cache file.
    Cached(PathBuf),
    /// Embedded now, but for the chunks found in the embeddings table.
    Built {
        /// The cache file it was written to.
        file: PathBuf,
        /// Chunks whose vectors came from the table.
        from_table: usize,
    },
    /// Not available: retrieval is lexical, for this reason.
    Unavailable(String),
    /// Not asked for (no model configured): lexical by choice.
    Off,
}

/// One retrieved chunk.
#[derive(Clone, Debug)]
pub struct Hit<'a> {
    /// The chunk.
    pub chunk: &'a Chunk,
    /// Its score in the ranking asked for (BM25, cosine or fused).
    pub score: f32,
}

/// The indexed knowledge base.
pub struct KnowledgeBase {
    chunks: Vec<Chunk>,
    lexical: lexical::Bm25,
    embedder: Option<dense::Embedder>,
    vectors: Vec<Vec<f32>>,
    /// Each chunk's key in an embeddings table (`chunk_key`).
    keys: Vec<u64>,
    /// The dense side's state.
    pub dense: Dense,
    /// Files that were not indexed.
    pub rejected: Vec<Rejected>,
    /// For each chunk, the chunks it is linked with (either way).
    links: Vec<Vec<usize>>,
    /// `related` ids that name no chunk, as (chunk id, link).
    pub dangling: Vec<(String, String)>,
    /// Whether rankings let hits lift their linked sections (on by default).
    pub follow_links: bool,
    /// Time to read, chunk and index (including embedding on a cache miss).
    pub build_time: Duration,
}

/// The text that both indexes see for a chunk: where it sits, the
/// questions it answers, then its prose. Code inside fences is left out (its comments stay): keywords and
/// identifiers say little about what a component is for, and they drown the
/// one sentence that does.
fn indexed_text(c: &Chunk) -> String {
    let mut out = c.heading_line();
    for q in &c.questions {
        out.push('\n');
        out.push_str(q);
    }
    let mut in_fence = false;
    for line in c.text.lines() {
        let t = line.trim_start();
        if t.starts_with("```") || t.starts_with("~~~") {
            in_fence = !in_fence;
            continue;
        }
        let kept = if in_fence {
            t.strip_prefix("//")
        } else {
            Some(line)
        };
        if let Some(l) = kept {
            out.push('\n');
            out.push_str(l.trim());
        }
    }
    out
}

/// Whether chunk `id` belongs to the section `label` (the section's first
/// chunk, or a further part `{label}.2`, ...).
pub fn in_section(label: &str, id: &str) -> bool {
    id == label || id.strip_prefix(label).is_some_and(|r| r.starts_with('.'))
}

/// The chunks each chunk is linked with, both ways (a link names every part
/// of a section), and the links that name nothing.
fn resolve_links(chunks: &[Chunk]) -> (Vec<Vec<usize>>, Vec<(String, String)>) {
    // Slugs hold no '.', so a chunk's section is its id without a `.{k}`
    // part number after the last '/'.
    let section = |id: &str| -> String {
        match id.rsplit_once('.') {
            Some((head, part)) if !part.is_empty() && part.bytes().all(|b| b.is_ascii_digit()) => {
                head.to_string()
            }
            _ => id.to_string(),
        }
    };
    let mut parts: std::collections::HashMap<String, Vec<usize>> = Default::default();
    for (j, c) in chunks.iter().enumerate() {
        parts.entry(section(&c.id)).or_default().push(j);
    }
    let mut links = vec![Vec::new(); chunks.len()];
    let mut dangling = Vec::new();
    for (i, c) in chunks.iter().enumerate() {
        for to in &c.related {
            let Some(hits) = parts.get(to) else {
                dangling.push((c.id.clone(), to.clone()));
                continue;
            };
            for &j in hits.iter().filter(|&&j| j != i) {
                links[i].push(j);
                links[j].push(i);
            }
        }
    }
    for l in &mut links {
        l.sort_unstable();
        l.dedup();
    }
    (links, dangling)
}

/// Documents under `dirs`, as (name, path, text), sorted by name; bad files go
/// to `rejected` with the reason.
fn read_documents(
    dirs: &[PathBuf],
    rejected: &mut Vec<Rejected>,
) -> Result<Vec<(String, PathBuf, String)>> {
    let mut docs = Vec::new();
    for dir in dirs {
        if !dir.is_dir() {
            bail!("knowledge folder {} does not exist", dir.display());
        }
        let mut stack = vec![dir.clone()];
        while let Some(d) = stack.pop() {
            let entries =
                std::fs::read_dir(&d).with_context(|| format!("reading {}", d.display()))?;
            for entry in entries {
                let path = entry?.path();
                if path.is_dir() {
                    stack.push(path);
                    continue;
                }
                let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("");
                if !EXTENSIONS.contains(&ext.to_ascii_lowercase().as_str()) {
                    continue;
                }
                let rel = path.strip_prefix(dir).unwrap_or(&path).with_extension("");
                let name = rel.to_string_lossy().replace('\\', "/");
                let text = std::fs::read(&path)
                    .map_err(anyhow::Error::from)
                    .and_then(|b| chunk::document_text(&name, &b).map(str::to_string));
                match text {
                    Ok(t) => docs.push((name, path, t)),
                    Err(e) => rejected.push(Rejected {
                        path,
                        reason: e.to_string(),
                    }),
                }
            }
        }
    }
    docs.sort_by(|a, b| a.0.cmp(&b.0));
    if let Some(w) = docs.windows(2).find(|w| w[0].0 == w[1].0) {
        bail!(
            "two documents are both named `{}` ({} and {}): rename one",
            w[0].0,
            w[0].1.display(),
            w[1].1.display()
        );
    }
    Ok(docs)
}

impl KnowledgeBase {
    /// Reads, chunks and indexes the documents of `options`, embedding them
    /// unless the cache holds this exact base already.
    pub fn build(options: &Options) -> Result<Self> {
        let start = Instant::now();
        let mut rejected = Vec::new();
        let mut docs = read_documents(&options.dirs, &mut rejected)?;
        docs.retain(|(name, _, _)| !options.leave_out.contains(name));
        if docs.is_empty() {
            bail!("no documents (.md, .markdown, .txt) in {:?}", options.dirs);
        }
        let chunks: Vec<Chunk> = docs
            .iter()
            .flat_map(|(n, _, t)| chunk::chunk(n, t))
            .collect();
        let texts: Vec<String> = chunks.iter().map(indexed_text).collect();
        let lexical = lexical::Bm25::build(texts.iter().map(String::as_str));
        let (links, mut dangling) = resolve_links(&chunks);
        // A link into a document left out on purpose is not a broken link.
        dangling.retain(|(_, to)| {
            !options
                .leave_out
                .iter()
                .any(|d| to.split('/').next() == Some(d.as_str()))
        });
        let mut base = Self {
            chunks,
            lexical,
            embedder: None,
            vectors: Vec::new(),
            keys: Vec::new(),
            dense: Dense::Off,
            rejected,
            links,
            dangling,
            follow_links: true,
            build_time: Duration::ZERO,
        };
        if let Some(dir) = &options.model {
            match dense::Embedder::load(dir) {
                Ok(e) => {
                    let mut parts: Vec<&[u8]> = Vec::new();
                    let version = INDEX_VERSION.to_le_bytes();
                    let fp = e.fingerprint.to_le_bytes();
                    parts.extend([&version[..], &fp[..]]);
                    // What is embedded, so a change of chunking or of
                    // indexed text misses the cache as an edited document does.
                    for (c, t) in base.chunks.iter().zip(&texts) {
                        parts.extend([c.id.as_bytes(), t.as_bytes()]);
                    }
                    let key = dense::fnv1a(&parts);
                    let keys: Vec<u64> = base
                        .chunks
                        .iter()
                        .zip(&texts)
                        .map(|(c, t)| chunk_key(e.fingerprint, &c.id, t))
                        .collect();
                    let file = options.cache_dir.join(format!("knowledge-{key:016x}.bin"));
                    let ids: Vec<&str> = base.chunks.iter().map(|c| c.id.as_str()).collect();
                    match read_cache(&file, &ids) {
                        Some(v) => {
                            base.vectors = v;
                            base.dense = Dense::Cached(file);
                        }
                        None => {
                            let table = options
                                .embeddings
                                .as_deref()
                                .and_then(read_table)
                                .unwrap_or_default();
                            let missing: Vec<usize> = (0..keys.len())
                                .filter(|&i| !table.contains_key(&keys[i]))
                                .collect();
                            let refs: Vec<&str> =
                                missing.iter().map(|&i| texts[i].as_str()).collect();
                            let mut embedded = e.embed(&refs)?.into_iter();
                            base.vectors = keys
                                .iter()
                                .map(|k| match table.get(k) {
                                    Some(v) => v.clone(),
                                    None => embedded.next().unwrap_or_default(),
                                })
                                .collect();
                            write_cache(&file, &ids, &base.vectors).with_context(|| {
                                format!("writing the index cache {}", file.display())
                            })?;
                            base.dense = Dense::Built {
                                file,
                                from_table: keys.len() - missing.len(),
                            };
                        }
                    }
                    base.keys = keys;
                    base.embedder = Some(e);
                }
                Err(e) => base.dense = Dense::Unavailable(format!("{e:#}")),
            }
        }
        base.build_time = start.elapsed();
        Ok(base)
    }

    /// Writes every chunk's embedding, keyed by its text and the model, as
    /// a table a later build reads (`Options::embeddings`); an error on a
    /// lexical base.
    pub fn write_embeddings(&self, file: &Path) -> Result<()> {
        if self.embedder.is_none() {
            bail!("no embeddings to write: the base is lexical only");
        }
        let dim = self.vectors.first().map_or(0, Vec::len);
        let mut out = TABLE_MAGIC.to_vec();
        out.extend((self.keys.len() as u32).to_le_bytes());
        out.extend((dim as u32).to_le_bytes());
        for (k, v) in self.keys.iter().zip(&self.vectors) {
            out.extend(k.to_le_bytes());
            v.iter().for_each(|x| out.extend(x.to_le_bytes()));
        }
        write_whole(file, &out).with_context(|| format!("writing {}", file.display()))
    }

    /// The embedding of the chunk with this id (none on a lexical base).
    pub fn embedding(&self, id: &str) -> Option<&[f32]> {
        let i = self.chunks.iter().position(|c| c.id == id)?;
        self.vectors.get(i).map(Vec::as_slice)
    }

    /// Every chunk, in document order.
    pub fn chunks(&self) -> &[Chunk] {
        &self.chunks
    }

    /// Whether any section names related ones.
    pub fn has_links(&self) -> bool {
        self.links.iter().any(|l| !l.is_empty())
    }

    /// Whether queries can be ranked densely.
    pub fn has_dense(&self) -> bool {
        self.embedder.is_some()
    }

    /// What a user should be told once: files left out, and a lexical
    /// fallback when the model was asked for but could not be loaded.
    pub fn warnings(&self) -> Vec<String> {
        let mut out: Vec<String> = self
            .rejected
            .iter()
            .map(|r| format!("skipped {}: {}", r.path.display(), r.reason))
            .chain(self.dangling.iter().map(|(from, to)| {
                format!("section `{from}` is related to `{to}`, which is no chunk of the base: the link is ignored")
            }))
            .collect();
        if let Dense::Unavailable(why) = &self.dense {
            out.push(format!(
                "knowledge retrieval is lexical only (BM25): the embedding model is unavailable: {why}"
            ));
        }
        out
    }

    /// The `k` best chunks for `query`. Dense and fused ranking fall back to
    /// lexical when the model is unavailable (see [`KnowledgeBase::warnings`]).
    pub fn query(&self, query: &str, k: usize, mode: Mode) -> Result<Vec<Hit<'_>>> {
        let lexical = || {
            let s = self.lexical.scores(query);
            ranking(s.into_iter().map(|x| (x > 0.0).then_some(x)))
        };
        let mut lists = match (mode, &self.embedder) {
            (Mode::Lexical, _) | (_, None) => vec![lexical()],
            (Mode::Dense, Some(e)) => vec![self.dense_ranking(e, query)?],
            (Mode::Fused, Some(e)) => vec![lexical(), self.dense_ranking(e, query)?],
        };
        if self.follow_links && self.has_links() {
            let first = fuse(self.chunks.len(), &lists);
            lists.push(self.linked(&first));
        }
        let ranked = fuse(self.chunks.len(), &lists);
        Ok(ranked
            .into_iter()
            .take(k)
            .map(|(i, score)| Hit {
                chunk: &self.chunks[i],
                score,
            })
            .collect())
    }

    fn dense_ranking(&self, e: &dense::Embedder, query: &str) -> Result<Vec<(usize, f32)>> {
        let q = e.embed(&[query])?.remove(0);
        Ok(ranking(
            self.vectors.iter().map(|v| Some(dense::cosine(&q, v))),
        ))
    }

    /// The ranking by links: a chunk is placed where it or its best-placed
    /// neighbour stood in `first` (itself first on a tie), so the sections a
    /// top hit names come up with it.
    fn linked(&self, first: &[(usize, f32)]) -> Vec<(usize, f32)> {
        let mut place = vec![None; self.chunks.len()];
        for (rank, (i, _)) in first.iter().enumerate() {
            place[*i] = Some(2 * rank);
        }
        ranking(self.links.iter().enumerate().map(|(i, ns)| {
            let via = ns.iter().filter_map(|&n| place[n]).min().map(|p| p + 1);
            place[i]
                .into_iter()
                .chain(via)
                .min()
                .map(|key| -(key as f32))
        }))
    }
}

/// Reciprocal-rank fusion of rankings of `n` chunks; a single ranking is
/// kept as it is, with its own scores.
fn fuse(n: usize, lists: &[Vec<(usize, f32)>]) -> Vec<(usize, f32)> {
    if let [only] = lists {
        return only.clone();
    }
    let mut fused = vec![0.0f32; n];
    for list in lists {
        for (rank, (i, _)) in list.iter().enumerate() {
            fused[*i] += 1.0 / (RRF_K + rank as f32 + 1.0);
        }
    }
    ranking(fused.into_iter().map(|x| (x > 0.0).then_some(x)))
}

/// Indices of the present scores, best first (ties by index, so the order is
/// deterministic).
fn ranking(scores: impl Iterator<Item = Option<f32>>) -> Vec<(usize, f32)> {
    let mut v: Vec<(usize, f32)> = scores
        .enumerate()
        .filter_map(|(i, s)| s.map(|s| (i, s)))
        .collect();
    v.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
    v
}

const CACHE_MAGIC: &[u8; 4] = b"CRLK";

/// The cached vectors if `file` holds exactly these chunks; anything else
/// (missing, truncated, other chunks) is a miss.
fn read_cache(file: &Path, ids: &[&str]) -> Option<Vec<Vec<f32>>> {
    let bytes = std::fs::read(file).ok()?;
    let mut r = Cursor(bytes.strip_prefix(CACHE_MAGIC)?);
    let (count, dim) = (r.u32()?, r.u32()?);
    if count != ids.len() {
        return None;
    }
    let mut out = Vec::with_capacity(count);
    for id in ids {
        let len = r.u32()?;
        if r.take(len)? != id.as_bytes() {
            return None;
        }
        out.push(r.f32s(dim)?);
    }
    r.0.is_empty().then_some(out)
}

/// Reads a byte string front to back; `None` once it runs out.
struct Cursor<'a>(&'a [u8]);

impl<'a> Cursor<'a> {
    fn take(&mut self, n: usize) -> Option<&'a [u8]> {
        let (head, rest) = self.0.split_at_checked(n)?;
        self.0 = rest;
        Some(head)
    }

    fn u32(&mut self) -> Option<usize> {
        let b = self.take(4)?;
        Some(u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize)
    }

    fn u64(&mut self) -> Option<u64> {
        Some(u64::from_le_bytes(self.take(8)?.try_into().ok()?))
    }

    fn f32s(&mut self, n: usize) -> Option<Vec<f32>> {
        let raw = self.take(n.checked_mul(4)?)?;
        Some(
            raw.chunks_exact(4)
                .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                .collect(),
        )
    }
}

/// A chunk's key in an embeddings table: its text, under the model that
/// embeds it and the chunking that cut it.
fn chunk_key(fingerprint: u64, id: &str, text: &str) -> u64 {
    let version = INDEX_VERSION.to_le_bytes();
    let fp = fingerprint.to_le_bytes();
    dense::fnv1a(&[&version, &fp, id.as_bytes(), text.as_bytes()])
}

const TABLE_MAGIC: &[u8; 4] = b"CRLE";

/// An embeddings table: magic, count, dimension, then (key, vector) pairs;
/// `None` if the file is missing or not whole.
fn read_table(file: &Path) -> Option<std::collections::HashMap<u64, Vec<f32>>> {
    let bytes = std::fs::read(file).ok()?;
    let mut r = Cursor(bytes.strip_prefix(TABLE_MAGIC)?);
    let (count, dim) = (r.u32()?, r.u32()?);
    let mut out = std::collections::HashMap::with_capacity(count);
    for _ in 0..count {
        let key = r.u64()?;
        out.insert(key, r.f32s(dim)?);
    }
    r.0.is_empty().then_some(out)
}

/// Writes the cache file of these chunks' vectors.
fn write_cache(file: &Path, ids: &[&str], vectors: &[Vec<f32>]) -> Result<()> {
    let dim = vectors.first().map_or(0, Vec::len);
    let mut out = CACHE_MAGIC.to_vec();
    out.extend((ids.len() as u32).to_le_bytes());
    out.extend((dim as u32).to_le_bytes());
    for (id, v) in ids.iter().zip(vectors) {
        out.extend((id.len() as u32).to_le_bytes());
        out.extend(id.as_bytes());
        v.iter().for_each(|x| out.extend(x.to_le_bytes()));
    }
    write_whole(file, &out)
}

/// Writes `bytes` through a temporary file, so a crash never leaves a
/// half-written file under the real name.
fn write_whole(file: &Path, bytes: &[u8]) -> Result<()> {
    if let Some(dir) = file.parent() {
        std::fs::create_dir_all(dir)?;
    }
    let tmp = file.with_extension(format!("tmp{}", std::process::id()));
    std::fs::write(&tmp, bytes)?;
    std::fs::rename(&tmp, file)?;
    Ok(())
}
