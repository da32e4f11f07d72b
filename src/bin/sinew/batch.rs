//! `sinew batch`: every item of a manifest (clips × conditions), several at once, resumable.

use std::path::PathBuf;

use anyhow::{Context, Result};

/// Arguments of `sinew batch`.
#[derive(clap::Args)]
pub struct BatchArgs {
    /// The manifest: `.json` (a list of items, or `clips` × `conditions`) or `.csv` (columns
    /// id, motion, model, t0, t1, conditions, format); see `sinew::batch`.
    pub manifest: PathBuf,
    /// Output folder: `ID.mot` and `ID.report.json` per item (`ID.error.txt` when it failed),
    /// `summary.csv` and `summary.json`.
    #[arg(long)]
    pub out: PathBuf,
    /// Run items again whose report says they are finished.
    #[arg(long)]
    pub force: bool,
    /// Items computed at once, each on one thread (default: one per core).
    #[arg(long, default_value_t = 0)]
    pub jobs: usize,
    /// Only shard `I/N` of the items (items I, I+N, I+2N, … in manifest order), e.g. a Slurm
    /// array task: `--shard $SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT`. The summary is then
    /// `summary-I-of-N`.
    #[arg(long, value_parser = parse_shard)]
    pub shard: Option<(usize, usize)>,
}

fn parse_shard(s: &str) -> Result<(usize, usize), String> {
    let (i, n) = s.split_once('/').ok_or_else(|| format!("expected I/N, got `{s}`"))?;
    let i: usize = i.trim().parse().map_err(|_| format!("shard index `{i}`: not a whole number"))?;
    let n: usize = n.trim().parse().map_err(|_| format!("shard count `{n}`: not a whole number"))?;
    if n == 0 || i >= n {
        return Err(format!("shard {i}/{n}: expected 0 ≤ I < N"));
    }
    Ok((i, n))
}

/// Runs `sinew batch`: exits non-zero when an item failed (after running all of them).
pub fn run(args: BatchArgs) -> Result<()> {
    let mut items = sinew::batch::read_manifest(&args.manifest)?;
    let summary = match args.shard {
        Some((i, n)) => {
            items = sinew::batch::shard(&items, i, n)?;
            format!("summary-{i}-of-{n}")
        }
        None => "summary".to_owned(),
    };
    let bar = if std::io::IsTerminal::is_terminal(&std::io::stderr()) {
        indicatif::ProgressBar::new(items.len() as u64)
    } else {
        indicatif::ProgressBar::hidden()
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template("{elapsed:>4} [{bar:30}] {pos}/{len} items (eta {eta}) {msg}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let start = std::time::Instant::now();
    let options = sinew::batch::BatchOptions { force: args.force, jobs: args.jobs };
    let records = sinew::batch::run_batch(&items, &args.out, options, &|r| {
        bar.inc(1);
        bar.set_message(format!("{}: {:?}", r.id, r.status));
        if !bar.is_hidden() {
            return;
        }
        eprintln!("{}: {:?} ({}) {}", r.id, r.status, r.verdict, r.message);
    })?;
    bar.finish_and_clear();
    sinew::batch::write_summary(&args.out, &summary, &records).context("writing the summary")?;
    let count = |s| records.iter().filter(|r| r.status == s).count();
    use sinew::batch::ItemStatus::{Done, Failed, Skipped};
    let feasible = records.iter().filter(|r| r.verdict == "feasible").count();
    eprintln!(
        "{} items in {:.1} s: {} done, {} skipped (finished before), {} failed; {feasible} converged and feasible -> {}",
        records.len(),
        start.elapsed().as_secs_f64(),
        count(Done),
        count(Skipped),
        count(Failed),
        args.out.join(format!("{summary}.csv")).display()
    );
    // Every result that is not converged and feasible is said (with the progress bar shown,
    // the items' lines were not printed).
    for r in records.iter().filter(|r| r.verdict != "feasible") {
        match r.status {
            Failed => eprintln!("failed: {}: {}", r.id, r.message),
            _ => eprintln!("warning: {}: {}: {} (see {}.report.json)", r.id, r.verdict, r.message, r.id),
        }
    }
    anyhow::ensure!(count(Failed) == 0, "{} of {} items failed (see {summary}.csv)", count(Failed), records.len());
    Ok(())
}
