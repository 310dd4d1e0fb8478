//! `corral report`: an evolution run's HTML report and figures.

use anyhow::Result;
use corral_evolve::report;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct Args {
    /// The run directory.
    run_dir: PathBuf,
    /// Where to write it (default RUN_DIR/report.html).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Also write every figure into this folder, as SVG and PNG.
    #[arg(long)]
    figures: Option<PathBuf>,
}

pub fn run(a: &Args) -> Result<()> {
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| a.run_dir.join("report.html"));
    let bytes = report::write(&a.run_dir, &out)?;
    println!("report {} ({bytes} bytes)", out.display());
    if let Some(dir) = &a.figures {
        let files = report::figures::export(&a.run_dir, dir)?;
        println!("{} figure files in {}", files.len(), dir.display());
    }
    Ok(())
}
