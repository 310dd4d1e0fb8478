//! The report's figures as files, for papers and slides: each as a
//! standalone SVG and as a PNG rasterised with resvg.

use super::render;
use crate::run_dir::write_atomic;
use anyhow::{Context, Result};
use resvg::{tiny_skia, usvg};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// What the page's stylesheet gives the figures' text, written into each file.
const STYLE: &str =
    "<style>text{font:11px DejaVu Sans,sans-serif;fill:#333}.rule{fill:#555}</style>";

/// `svg` as a file of its own: the namespace and the styles it had in the page.
fn standalone(svg: &str) -> String {
    let body = svg.strip_prefix("<svg").unwrap_or(svg);
    let tag_end = body.find('>').map_or(0, |i| i + 1);
    format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\"{}{STYLE}{}\n",
        &body[..tag_end],
        &body[tag_end..]
    )
}

/// `svg` rasterised at twice its size, on white.
fn png(svg: &str, options: &usvg::Options<'_>) -> Result<Vec<u8>> {
    let tree = usvg::Tree::from_str(svg, options).context("parsing a figure's SVG")?;
    let size = tree.size().to_int_size();
    let mut pixmap = tiny_skia::Pixmap::new(2 * size.width(), 2 * size.height())
        .context("a figure has no area")?;
    pixmap.fill(tiny_skia::Color::WHITE);
    resvg::render(
        &tree,
        tiny_skia::Transform::from_scale(2.0, 2.0),
        &mut pixmap.as_mut(),
    );
    pixmap.encode_png().context("encoding a figure as PNG")
}

/// Writes every figure of the report of `run_dir` into `out` as
/// `{kind}-{n}.svg` and `.png`; returns the files written.
pub fn export(run_dir: &Path, out: &Path) -> Result<Vec<PathBuf>> {
    let page = render(run_dir)?;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let mut options = usvg::Options::default();
    options.fontdb_mut().load_system_fonts();
    let mut seen: BTreeMap<String, usize> = BTreeMap::new();
    let mut files = Vec::new();
    for fig in &page.figures {
        let n = seen.entry(fig.kind.clone()).or_default();
        *n += 1;
        let file = standalone(&fig.svg);
        let kind = &fig.kind;
        let stem = out.join(format!("{kind}-{n}"));
        let (svg_path, png_path) = (stem.with_extension("svg"), stem.with_extension("png"));
        write_atomic(&svg_path, file.as_bytes())?;
        let bytes = png(&file, &options).with_context(|| format!("{}", svg_path.display()))?;
        write_atomic(&png_path, &bytes)?;
        files.extend([svg_path, png_path]);
    }
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_figure_is_made_standalone_and_rasterised() {
        let svg = "<svg viewBox=\"0 0 10 10\" width=\"10\" height=\"10\"><rect width=\"5\" height=\"5\"/></svg>";
        let file = standalone(svg);
        assert!(file.starts_with("<svg xmlns=\"http://www.w3.org/2000/svg\" viewBox"));
        assert!(file.contains("<style>") && file.contains("<rect"));
        let bytes = png(&file, &usvg::Options::default()).unwrap();
        assert_eq!(&bytes[1..4], b"PNG");
    }
}
