//! The lexical index: Okapi BM25 over words with a light English stemmer.
//! It needs no model, so retrieval always works.

use std::collections::HashMap;

/// BM25's term-frequency saturation and length normalisation (the usual
/// defaults of Robertson and Zaragoza).
const K1: f32 = 1.2;
const B: f32 = 0.75;

/// Words too common to tell chunks apart.
const STOPWORDS: &[&str] = &[
    "a", "an", "and", "are", "as", "at", "be", "by", "can", "do", "does", "for", "from", "how",
    "i", "if", "in", "into", "is", "it", "its", "me", "my", "of", "on", "or", "should", "so",
    "that", "the", "their", "them", "then", "there", "these", "they", "this", "to", "too", "was",
    "we", "what", "when", "which", "while", "who", "why", "will", "with", "would", "you", "your",
];

/// Strips the commonest inflections so that `pursuers`, `pursuer` and
/// `pursuing` share a term; not a full Porter stemmer, deliberately.
fn stem(word: &str) -> &str {
    for suffix in ["ing", "ers", "ies", "ed", "es", "er", "ly", "s"] {
        if let Some(root) = word.strip_suffix(suffix)
            && root.len() >= 3
            && !(suffix == "s" && root.ends_with('s'))
        {
            return root;
        }
    }
    word
}

/// Lowercased, stemmed words of `text` without stopwords.
pub fn terms(text: &str) -> Vec<String> {
    text.split(|c: char| !c.is_alphanumeric())
        .filter(|w| !w.is_empty())
        .map(str::to_lowercase)
        .filter(|w| !STOPWORDS.contains(&w.as_str()))
        .map(|w| stem(&w).to_string())
        .collect()
}

/// An inverted index over documents given as text.
pub struct Bm25 {
    /// term -> (document, frequency) postings.
    postings: HashMap<String, Vec<(u32, u32)>>,
    lengths: Vec<f32>,
    mean_length: f32,
}

impl Bm25 {
    /// Indexes `docs` (document `i` is `docs[i]`).
    pub fn build<'a>(docs: impl IntoIterator<Item = &'a str>) -> Self {
        let mut postings: HashMap<String, Vec<(u32, u32)>> = HashMap::new();
        let mut lengths = Vec::new();
        for (d, text) in docs.into_iter().enumerate() {
            let words = terms(text);
            lengths.push(words.len() as f32);
            let mut tf: HashMap<String, u32> = HashMap::new();
            for w in words {
                *tf.entry(w).or_default() += 1;
            }
            for (w, f) in tf {
                postings.entry(w).or_default().push((d as u32, f));
            }
        }
        let mean_length = lengths.iter().sum::<f32>() / lengths.len().max(1) as f32;
        Self {
            postings,
            lengths,
            mean_length,
        }
    }

    /// Scores of every document for `query` (0 where no term matches).
    pub fn scores(&self, query: &str) -> Vec<f32> {
        let n = self.lengths.len() as f32;
        let mut out = vec![0.0; self.lengths.len()];
        let mut q = terms(query);
        q.sort();
        q.dedup();
        for term in q {
            let Some(list) = self.postings.get(&term) else {
                continue;
            };
            let df = list.len() as f32;
            let idf = ((n - df + 0.5) / (df + 0.5) + 1.0).ln();
            for &(d, f) in list {
                let f = f as f32;
                let norm = K1 * (1.0 - B + B * self.lengths[d as usize] / self.mean_length);
                out[d as usize] += idf * f * (K1 + 1.0) / (f + norm);
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stems_and_stopwords() {
        assert_eq!(
            terms("The pursuers were pursuing"),
            ["pursu", "were", "pursu"]
        );
        assert_eq!(stem("chases"), "chas");
        assert_eq!(stem("glass"), "glass");
        assert_eq!(stem("bus"), "bus");
    }

    #[test]
    fn ranks_the_matching_document_first() {
        let docs = [
            "Apollonius circle: the evader's dominance region shrinks as pursuers close in.",
            "Potential-based shaping keeps the optimal policy unchanged.",
            "Pursuers spaced 120 degrees apart encircle the evader.",
        ];
        let index = Bm25::build(docs);
        let s = index.scores("encircle evader with spacing of 120 degrees");
        let best = (0..3).max_by(|&a, &b| s[a].total_cmp(&s[b])).unwrap();
        assert_eq!(best, 2, "{s:?}");
        assert_eq!(index.scores("zebra"), [0.0; 3]);
        // A rare term outweighs a common one.
        let s = index.scores("evader shaping");
        assert!(s[1] > s[0] && s[1] > s[2], "{s:?}");
    }
}
