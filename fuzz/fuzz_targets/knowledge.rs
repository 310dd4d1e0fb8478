//! Knowledge-base documents: the size and text checks, then the chunker.
//! Every chunk names its document, keeps its lines within the document's,
//! and no two chunks share an id.
#![no_main]

use corral_evolve::rag::chunk::{chunk, document_text};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = document_text("fuzz", data) else {
        return;
    };
    let chunks = chunk("fuzz", text);
    let lines = text.lines().count();
    let mut ids = std::collections::HashSet::new();
    for c in &chunks {
        assert_eq!(c.document, "fuzz");
        assert!(
            c.lines.0 <= c.lines.1 && c.lines.1 <= lines,
            "{:?} of {lines}",
            c.lines
        );
        assert!(ids.insert(c.id.clone()), "two chunks are {}", c.id);
        let _ = c.heading_line();
    }
});
