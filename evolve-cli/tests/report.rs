//! The run report of a short offline evolution: self-contained, complete,
//! the same bytes every time, untrusted program text escaped, and rendered
//! by Debian's headless Chromium into a page whose figures and tables are
//! there and drawn.

mod common;

use common::bin::{corral_ok, evolve_config, temp_dir, with_config};

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

/// One short run shared by the tests: two generations of two candidates.
fn run() -> &'static Path {
    static RUN: OnceLock<PathBuf> = OnceLock::new();
    RUN.get_or_init(|| {
        let dir = temp_dir("run");
        let cfg = evolve_config(&dir.join("evolve.toml"), "trials = 50\nworkers = 2\n", 3000);
        let run = dir.join("run");
        corral_ok(&with_config("evolve --seed 5", &cfg, &run));
        run
    })
}

fn count(haystack: &str, needle: &str) -> usize {
    haystack.matches(needle).count()
}

#[test]
fn the_report_is_self_contained_complete_and_reproducible() {
    let run = run();
    let html = std::fs::read_to_string(run.join("report.html")).unwrap();
    // Nothing loaded from elsewhere, nothing run.
    for banned in [
        "<script", "<link", "<img", "<iframe", " src=", " href=", "url(",
    ] {
        assert!(!html.contains(banned), "the report contains {banned}");
    }
    for id in [
        "task",
        "knowledge",
        "generations",
        "analyzer",
        "training",
        "trajectories",
        "evaluation",
        "cost",
    ] {
        assert!(
            html.contains(&format!("<h2 id=\"{id}\">")),
            "no {id} section"
        );
    }
    for kind in [
        "sparsity",
        "variance",
        "mse",
        "training-success",
        "training-return",
    ] {
        assert_eq!(
            count(&html, &format!("data-kind=\"{kind}\"")),
            1,
            "figure {kind}"
        );
    }
    // Both generations' programs, the second labelled against its parent.
    assert_eq!(count(&html, "<pre class=\"program\">"), 4);
    let labels = [
        "weight adjustment",
        "component adjustment",
        "new component",
        "removal",
    ];
    let labelled = count(&html, "<span class=\"label\">");
    assert!(labelled >= 2, "{labelled} labels");
    assert!(
        labels
            .iter()
            .any(|l| html.contains(&format!("<span class=\"label\">{l}")))
    );
    // Generation 0's best against the final one, two recorded episodes each
    // (one picture set when generation 0's best stayed the best).
    let outcome: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("outcome.json")).unwrap()).unwrap();
    let g0: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("iter-00/summary.json")).unwrap())
            .unwrap();
    let pictures = if outcome["best"] == g0["best"] { 2 } else { 4 };
    assert_eq!(count(&html, "data-kind=\"trajectory\""), pictures);
    assert_eq!(count(&html, "class=\"trajectory\""), pictures * 4);
    // Four candidates and greedy pursuit in the evaluation table.
    let table = html.split("<table class=\"evaluation\">").nth(1).unwrap();
    let table = table.split("</table>").next().unwrap();
    assert_eq!(count(table, "<tr"), 1 + 4 + 1);
    assert!(table.contains("(best)") && table.contains("greedy pursuit"));

    // `corral report` rewrites the page the run wrote, byte for byte.
    let again = run.parent().unwrap().join("again.html");
    corral_ok(&[
        "report",
        run.to_str().unwrap(),
        "--out",
        again.to_str().unwrap(),
    ]);
    assert_eq!(std::fs::read_to_string(&again).unwrap(), html);
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let target = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &target);
        } else {
            std::fs::copy(e.path(), &target).unwrap();
        }
    }
}

#[test]
fn untrusted_program_text_is_escaped() {
    let copy = temp_dir("escaped").join("run");
    copy_dir(run(), &copy);
    let program = copy.join("iter-01/cand-1/program.rhai");
    let hostile = "// </pre><script>alert(1)</script><img src=x onerror=\"alert(2)\"> & 'q'\n";
    let text = std::fs::read_to_string(&program).unwrap();
    std::fs::write(&program, format!("{hostile}{text}")).unwrap();
    corral_ok(&["report", copy.to_str().unwrap()]);
    let html = std::fs::read_to_string(copy.join("report.html")).unwrap();
    assert!(!html.contains("<script") && !html.contains("<img"));
    assert!(html.contains(
        "&lt;/pre&gt;&lt;script&gt;alert(1)&lt;/script&gt;&lt;img src=x onerror=&quot;alert(2)&quot;&gt; &amp; &#39;q&#39;"
    ));
}

/// Debian's Chromium, headless, with the machine notes' flags (no
/// background networking on a closed network) and a fresh profile.
/// `corral report --figures` writes each figure on the page, and only
/// those, as a standalone SVG and a PNG.
#[test]
fn every_figure_on_the_page_is_exported() {
    let run = run();
    let out = temp_dir("figures");
    corral_ok(&[
        "report",
        run.to_str().unwrap(),
        "--out",
        out.join("report.html").to_str().unwrap(),
        "--figures",
        out.join("figures").to_str().unwrap(),
    ]);
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    let kinds: Vec<&str> = html
        .split("data-kind=\"")
        .skip(1)
        .map(|k| k.split('"').next().unwrap())
        .collect();
    assert!(kinds.len() >= 7, "{} figures", kinds.len());
    let mut seen = std::collections::BTreeMap::<&str, usize>::new();
    for kind in &kinds {
        let n = seen.entry(kind).or_default();
        *n += 1;
        let stem = out.join("figures").join(format!("{kind}-{n}"));
        let svg = std::fs::read_to_string(stem.with_extension("svg")).unwrap();
        assert!(
            svg.starts_with("<svg xmlns=\"http://www.w3.org/2000/svg\""),
            "{svg:.80}"
        );
        let png = std::fs::read(stem.with_extension("png")).unwrap();
        assert_eq!(&png[1..4], b"PNG", "{}", stem.display());
    }
    let files = std::fs::read_dir(out.join("figures")).unwrap().count();
    assert_eq!(files, 2 * kinds.len());
}

fn chromium(profile: &Path, args: &[&str]) -> std::process::Output {
    let bin = ["/usr/bin/chromium", "/usr/bin/chromium-browser"]
        .into_iter()
        .find(|p| Path::new(p).exists())
        .expect("no Chromium: scripts/setup installs Debian's chromium");
    Command::new(bin)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--hide-scrollbars",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn the_report_renders_in_headless_chromium() {
    let run = run();
    let dir = temp_dir("chromium");
    let url = format!("file://{}", run.join("report.html").display());
    let dom = chromium(&dir.join("profile-dom"), &["--dump-dom", &url]);
    assert!(
        dom.status.success(),
        "{}",
        String::from_utf8_lossy(&dom.stderr)
    );
    let dom = String::from_utf8_lossy(&dom.stdout);
    // The browser's DOM, not our text: every figure parsed as SVG with
    // marks in it, every table with filled cells.
    let figures: Vec<&str> = dom.split("<figure").skip(1).collect();
    assert!(figures.len() >= 7, "{} figures", figures.len());
    for f in &figures {
        let f = f.split("</figure>").next().unwrap();
        assert!(f.contains("<svg"), "a figure without SVG: {f:.200}");
        let marks = [
            "<polyline",
            "<rect class=\"bar\"",
            "<rect class=\"band\"",
            "<circle",
        ]
        .iter()
        .map(|m| count(f, m))
        .sum::<usize>();
        assert!(
            marks > 0 || f.contains("no data"),
            "an empty figure: {f:.300}"
        );
    }
    let tables: Vec<&str> = dom.split("<table").skip(1).collect();
    assert!(tables.len() >= 4, "{} tables", tables.len());
    for t in &tables {
        let t = t.split("</table>").next().unwrap();
        assert!(count(t, "<tr") >= 2 && !t.contains("<td></td>"), "{t:.300}");
    }

    let png = dir.join("report.png");
    let shot = chromium(
        &dir.join("profile-shot"),
        &[
            &format!("--screenshot={}", png.display()),
            "--window-size=1200,2400",
            &url,
        ],
    );
    assert!(
        shot.status.success(),
        "{}",
        String::from_utf8_lossy(&shot.stderr)
    );
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&png).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!((info.width, info.height), (1200, 2400));
    let channels = info.color_type.samples();
    let pixels: Vec<&[u8]> = buf[..info.buffer_size()].chunks(channels).collect();
    let inked = pixels
        .iter()
        .filter(|p| p[..3].iter().any(|c| *c < 200))
        .count();
    let colours: std::collections::BTreeSet<&[u8]> = pixels.iter().map(|p| &p[..3]).collect();
    // Text, axes and coloured series: a blank or error page has neither.
    assert!(
        inked * 50 > pixels.len(),
        "only {inked} of {} pixels drawn",
        pixels.len()
    );
    assert!(colours.len() > 50, "{} colours", colours.len());
}
