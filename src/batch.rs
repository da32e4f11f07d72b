//! Many transformations: a manifest of clips × conditions run item by item, each item a
//! [`TransformJob`] through [`crate::job`], the same function whichever engine runs it —
//! [`run_batch`] (rayon on one machine, `sinew batch`), a Slurm array (`--shard I/N`), or Ray
//! and Dask workers from Python (`sinew.batch.run`), which call [`run_item`] per item.
//!
//! Each item writes `DIR/ID.EXT` (the motion) and `DIR/ID.report.json` (the job, the report,
//! the verdict and warnings), both atomically, the report last: an item whose report holds the
//! same job is finished and is skipped unless forced. A failed item writes `DIR/ID.error.txt`
//! and the batch goes on. [`write_summary`] writes `summary.csv` and `summary.json`.
//!
//! # Manifests
//! JSON, either a list of items (`{"id": …, "format": "mot", …the job's fields}`) or clips ×
//! conditions:
//!
//! ```json
//! { "model": "gait2392", "settings": {"iterations": 400}, "format": "mot",
//!   "clips": [{"name": "walk", "motion": "walk", "window": [0, 1.6]}],
//!   "conditions": {"base": {}, "limp": {"strength": {"right_leg": 0.2}}} }
//! ```
//!
//! (item ids `CLIP-CONDITION`), or CSV with a header naming the columns `id`, `motion`
//! (required), `model`, `t0`, `t1`, `conditions` (a conditions `.json` file) and `format`.
//! Relative paths are relative to the manifest's folder.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::job::{JobSettings, TransformJob};
use crate::transform::{Conditions, Verdict};

/// One item of a batch (as JSON: `{"id": …, "job": {…}, "format": "mot"}`, what an engine's
/// worker receives).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Item {
    /// Its name, unique in the manifest: the output files' stem (letters, digits, `.`, `_`, `-`).
    pub id: String,
    /// The transformation.
    pub job: TransformJob,
    /// The output's extension: `mot`, `sto`, `json` or `glb`.
    pub format: String,
}

/// Why a manifest could not be read (each names the file and the item, line or field).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum BatchError {
    /// The manifest could not be read.
    #[error(transparent)]
    Read(#[from] sinew_io::ImportError),
    /// A JSON manifest that does not parse or has unknown fields.
    #[error("{path}: {message}")]
    Json {
        /// The manifest.
        path: PathBuf,
        /// serde's message (with line and column) or what is wrong.
        message: String,
    },
    /// A CSV manifest's row or header is wrong.
    #[error("{path}:{line}: {message}")]
    Csv {
        /// The manifest.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// An item's id is not unique or not a file name.
    #[error("{path}: item `{id}`: {message}")]
    Item {
        /// The manifest.
        path: PathBuf,
        /// The item.
        id: String,
        /// What is wrong.
        message: String,
    },
    /// A shard `I/N` out of range.
    #[error("shard {index}/{count}: expected 0 ≤ I < N")]
    Shard {
        /// I.
        index: usize,
        /// N.
        count: usize,
    },
    /// The output folder cannot be made.
    #[error("{path}: cannot create the output folder: {source}")]
    OutDir {
        /// The folder.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
}

/// Output extensions an item may ask for.
pub const FORMATS: &[&str] = &["mot", "sto", "json", "glb"];

/// Largest manifest read \[bytes\].
pub const MAX_MANIFEST_BYTES: u64 = 16 << 20;

/// Reads a manifest (`.json` or `.csv`), checks every item (ids unique and file names, jobs'
/// settings and conditions valid, formats known) and resolves relative paths against its folder.
pub fn read_manifest(path: &Path) -> Result<Vec<Item>, BatchError> {
    let text = sinew_io::read_text(path, MAX_MANIFEST_BYTES)?;
    let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
    let is_csv = path.extension().is_some_and(|e| e.eq_ignore_ascii_case("csv"));
    let mut items = if is_csv { parse_csv(&text, path, &dir)? } else { parse_json(&text, path, &dir)? };
    for item in &mut items {
        item.job.motion = resolve(&dir, &item.job.motion, true);
        item.job.model = resolve(&dir, &item.job.model, false);
    }
    check_items(&items, path)?;
    Ok(items)
}

/// The items of shard `index` of `count` (items `index`, `index + count`, … in manifest order:
/// a Slurm array task takes `--shard $SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT`).
pub fn shard(items: &[Item], index: usize, count: usize) -> Result<Vec<Item>, BatchError> {
    if count == 0 || index >= count {
        return Err(BatchError::Shard { index, count });
    }
    Ok(items.iter().skip(index).step_by(count).cloned().collect())
}

fn check_items(items: &[Item], path: &Path) -> Result<(), BatchError> {
    let err = |id: &str, message: String| BatchError::Item { path: path.to_owned(), id: id.to_owned(), message };
    let mut seen = std::collections::HashSet::new();
    for item in items {
        let ok = !item.id.is_empty()
            && item.id.len() <= 200
            && !item.id.starts_with('.')
            && item.id.chars().all(|c| c.is_ascii_alphanumeric() || "._-".contains(c));
        if !ok {
            return Err(err(&item.id, "an id is a file name: letters, digits, `.`, `_` and `-`".into()));
        }
        if !seen.insert(item.id.to_ascii_lowercase()) {
            return Err(err(&item.id, "the id is used twice".into()));
        }
        if !FORMATS.contains(&item.format.as_str()) {
            return Err(err(&item.id, format!("format `{}`: expected one of {}", item.format, FORMATS.join(", "))));
        }
        item.job.settings.validate().map_err(|e| err(&item.id, e.to_string()))?;
        item.job.conditions.validate().map_err(|e| err(&item.id, e.to_string()))?;
    }
    Ok(())
}

/// A relative path against the manifest's folder (embedded names stay).
fn resolve(dir: &Path, name: &str, motion: bool) -> String {
    let embedded =
        if motion { crate::input::motion_file::is_embedded(name) } else { name == "gait2392" || name == "fullbody" };
    let p = Path::new(name);
    if embedded || p.is_absolute() || dir.as_os_str().is_empty() {
        name.to_owned()
    } else {
        dir.join(p).display().to_string()
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Matrix {
    #[serde(default)]
    model: Option<String>,
    #[serde(default)]
    settings: Option<JobSettings>,
    #[serde(default)]
    format: Option<String>,
    #[serde(default)]
    window_padding: Option<f64>,
    clips: Vec<Clip>,
    conditions: serde_json::Map<String, serde_json::Value>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Clip {
    #[serde(default)]
    name: Option<String>,
    motion: String,
    #[serde(default)]
    model: Option<String>,
    #[serde(default)]
    window: Option<[f64; 2]>,
}

fn parse_json(text: &str, path: &Path, dir: &Path) -> Result<Vec<Item>, BatchError> {
    let json_err = |e: serde_json::Error| BatchError::Json { path: path.to_owned(), message: e.to_string() };
    let value: serde_json::Value = serde_json::from_str(text).map_err(json_err)?;
    if let serde_json::Value::Array(rows) = value {
        return rows
            .into_iter()
            .enumerate()
            .map(|(k, row)| {
                let serde_json::Value::Object(mut map) = row else {
                    return Err(BatchError::Json {
                        path: path.to_owned(),
                        message: format!("item {k}: not an object"),
                    });
                };
                let take_str = |map: &mut serde_json::Map<String, serde_json::Value>, key: &str| {
                    map.remove(key).map(|v| v.as_str().map(str::to_owned).ok_or(key.to_owned()))
                };
                let bad = |key: String| BatchError::Json {
                    path: path.to_owned(),
                    message: format!("item {k}: `{key}` is not a string"),
                };
                let id = take_str(&mut map, "id").transpose().map_err(bad)?;
                let format = take_str(&mut map, "format").transpose().map_err(bad)?;
                let job: TransformJob = serde_json::from_value(serde_json::Value::Object(map))
                    .map_err(|e| BatchError::Json { path: path.to_owned(), message: format!("item {k}: {e}") })?;
                let id = id.unwrap_or_else(|| format!("{k:04}-{}", stem(&job.motion)));
                Ok(Item { id, job, format: format.unwrap_or_else(|| "mot".into()) })
            })
            .collect();
    }
    let m: Matrix = serde_json::from_value(value).map_err(json_err)?;
    let mut conds = Vec::new();
    for (name, c) in m.conditions {
        // A condition is an object, or the path of a conditions file.
        let cond = match c {
            serde_json::Value::String(file) => read_conditions(&dir.join(file))?,
            other => serde_json::from_value::<Conditions>(other).map_err(|e| BatchError::Json {
                path: path.to_owned(),
                message: format!("conditions `{name}`: {e}"),
            })?,
        };
        conds.push((name, cond));
    }
    let mut items = Vec::new();
    for clip in &m.clips {
        let clip_name = clip.name.clone().unwrap_or_else(|| stem(&clip.motion));
        for (name, cond) in &conds {
            let mut job = TransformJob::new(&clip.motion);
            if let Some(model) = clip.model.as_ref().or(m.model.as_ref()) {
                job.model.clone_from(model);
            }
            job.conditions = cond.clone();
            job.window = clip.window;
            if let Some(p) = m.window_padding {
                job.window_padding = p;
            }
            if let Some(s) = &m.settings {
                job.settings = s.clone();
            }
            items.push(Item {
                id: format!("{clip_name}-{name}"),
                job,
                format: m.format.clone().unwrap_or_else(|| "mot".into()),
            });
        }
    }
    Ok(items)
}

fn read_conditions(path: &Path) -> Result<Conditions, BatchError> {
    let text = sinew_io::read_text(path, MAX_MANIFEST_BYTES)?;
    Conditions::from_json(&text, path).map_err(|e| BatchError::Json { path: path.to_owned(), message: e.to_string() })
}

fn stem(name: &str) -> String {
    Path::new(name).file_stem().map_or_else(|| name.to_owned(), |s| s.to_string_lossy().into_owned())
}

/// Splits one CSV line (fields may be double-quoted, `""` inside quotes is a quote).
fn csv_fields(line: &str) -> Result<Vec<String>, String> {
    let mut out = Vec::new();
    let mut field = String::new();
    let mut chars = line.chars().peekable();
    let mut quoted = false;
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                field.push('"');
                chars.next();
            }
            ('"', true) => quoted = false,
            ('"', false) if field.trim().is_empty() => {
                field.clear();
                quoted = true;
            }
            (',', false) => out.push(std::mem::take(&mut field).trim().to_owned()),
            _ => field.push(c),
        }
    }
    if quoted {
        return Err("unterminated quote".into());
    }
    out.push(field.trim().to_owned());
    Ok(out)
}

fn parse_csv(text: &str, path: &Path, dir: &Path) -> Result<Vec<Item>, BatchError> {
    const COLUMNS: &[&str] = &["id", "motion", "model", "t0", "t1", "conditions", "format"];
    let err = |line: usize, message: String| BatchError::Csv { path: path.to_owned(), line, message };
    let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
    let Some((h, header)) = lines.next() else { return Err(err(1, "no header (columns: id, motion, …)".into())) };
    let header = csv_fields(header).map_err(|m| err(h + 1, m))?;
    for c in &header {
        if !COLUMNS.contains(&c.as_str()) {
            return Err(err(h + 1, format!("unknown column `{c}` (known: {})", COLUMNS.join(", "))));
        }
    }
    let col = |name: &str| header.iter().position(|c| c == name);
    let Some(motion_col) = col("motion") else { return Err(err(h + 1, "no `motion` column".into())) };
    let mut items = Vec::new();
    for (k, line) in lines {
        let f = csv_fields(line).map_err(|m| err(k + 1, m))?;
        if f.len() != header.len() {
            return Err(err(k + 1, format!("{} fields, the header has {}", f.len(), header.len())));
        }
        let get = |name: &str| col(name).map(|i| f[i].as_str()).filter(|s| !s.is_empty());
        let mut job = TransformJob::new(&f[motion_col]);
        if let Some(m) = get("model") {
            job.model = m.to_owned();
        }
        let num = |name: &str| {
            get(name)
                .map(|s| s.parse::<f64>().map_err(|_| err(k + 1, format!("{name} = `{s}`: not a number"))))
                .transpose()
        };
        match (num("t0")?, num("t1")?) {
            (Some(a), Some(b)) => job.window = Some([a, b]),
            (None, None) => {}
            _ => return Err(err(k + 1, "a window needs both t0 and t1".into())),
        }
        if let Some(c) = get("conditions") {
            job.conditions = read_conditions(&dir.join(c))?;
        }
        let cond_name = get("conditions").map_or_else(|| "base".to_owned(), stem);
        let id = get("id").map_or_else(|| format!("{}-{cond_name}", stem(&job.motion)), str::to_owned);
        items.push(Item { id, job, format: get("format").unwrap_or("mot").to_owned() });
    }
    Ok(items)
}

/// How an item ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ItemStatus {
    /// Computed now.
    Done,
    /// Finished in an earlier run (its report holds the same job).
    Skipped,
    /// Failed: its error is recorded, nothing else written.
    Failed,
}

/// One line of the summary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Record {
    /// The item's id.
    pub id: String,
    /// How it ended.
    pub status: ItemStatus,
    /// `feasible`, `not_converged`, `not_feasible` or `failed`.
    pub verdict: String,
    /// The verdict's words, or the error.
    pub message: String,
    /// `J` of the last pass \[N²·m²·s\] (`None` when failed).
    pub j: Option<f64>,
    /// Residual RMS `√(J/T)` of the last pass \[N·m\] (`None` when failed).
    pub residual_rms: Option<f64>,
    /// Iterations of all passes.
    pub iterations: u64,
    /// Computing time of the transformation \[s\] (of the run that made it, for a skipped item).
    pub seconds: f64,
    /// The motion written (relative to the output folder), empty when failed.
    pub output: String,
}

/// What [`run_item`] writes as `ID.report.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ItemReport {
    /// The job, as run.
    pub job: TransformJob,
    /// The summary line.
    pub record: Record,
    /// Warnings a user must see (unconverged passes, an infeasible result, the contact plan's).
    pub warnings: Vec<String>,
    /// The transformation's report (as `sinew transform --report`).
    pub report: crate::transform::TransformReport,
}

/// The files of item `id` in `dir`: motion, report, error.
#[must_use]
pub fn item_paths(dir: &Path, item: &Item) -> (PathBuf, PathBuf, PathBuf) {
    (
        dir.join(format!("{}.{}", item.id, item.format)),
        dir.join(format!("{}.report.json", item.id)),
        dir.join(format!("{}.error.txt", item.id)),
    )
}

fn verdict_name(v: Verdict) -> &'static str {
    match v {
        Verdict::Failed => "failed",
        Verdict::NotFeasible => "not_feasible",
        Verdict::NotConverged => "not_converged",
        Verdict::Feasible => "feasible",
    }
}

/// Runs one item into `dir` (which must exist) on `threads` threads (0: all cores): skipped
/// when its report holds the same job and its motion exists (unless `force`); a failure —
/// an error, a failed pass, even a panic — is recorded in `ID.error.txt` and returned, never
/// raised. Outputs are written atomically, the report last.
#[must_use]
pub fn run_item(item: &Item, dir: &Path, force: bool, threads: usize) -> Record {
    let (out, report_path, error_path) = item_paths(dir, item);
    if !force && out.exists() {
        let done = sinew_io::read_text(&report_path, 256 << 20)
            .ok()
            .and_then(|t| serde_json::from_str::<ItemReport>(&t).ok())
            .filter(|r| r.job == item.job);
        if let Some(r) = done {
            return Record { status: ItemStatus::Skipped, ..r.record };
        }
    }
    let failed = |message: String| {
        let _ = sinew_io::write_atomic(&error_path, format!("{}: {message}\n", item.id).as_bytes());
        Record {
            id: item.id.clone(),
            status: ItemStatus::Failed,
            verdict: "failed".into(),
            message,
            j: None,
            residual_rms: None,
            iterations: 0,
            seconds: 0.0,
            output: String::new(),
        }
    };
    let computed = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        let mut prepared = crate::job::prepare(&item.job, None).map_err(|e| e.to_string())?;
        prepared.options.threads = threads;
        let transformed = crate::job::execute(&prepared, &mut |_| crate::spacetime::Control::Continue)
            .map_err(|e| format!("the transformation failed: {e}"))?;
        Ok::<_, String>(crate::job::Outcome { prepared, transformed })
    }));
    let outcome = match computed {
        Ok(Ok(o)) => o,
        Ok(Err(e)) => return failed(e),
        Err(panic) => return failed(format!("internal error: {}", crate::job::panic_message(panic.as_ref()))),
    };
    let report = &outcome.transformed.report;
    let failures = crate::job::failures(&report.passes, false);
    if !failures.is_empty() {
        return failed(format!("the transformation failed: {}", failures.join("; ")));
    }
    if let Err(e) = outcome.save(&out, None) {
        return failed(e.to_string());
    }
    let (verdict, words) = report.verdict();
    let last = report.last();
    let record = Record {
        id: item.id.clone(),
        status: ItemStatus::Done,
        verdict: verdict_name(verdict).into(),
        message: words,
        j: last.map(|p| p.after.j),
        residual_rms: last.map(|p| p.residual.rms),
        iterations: report.passes.iter().map(|p| p.iterations).sum(),
        seconds: report.seconds,
        output: out.file_name().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default(),
    };
    let mut warnings = outcome.prepared.contact_messages();
    warnings.extend(crate::job::warnings(&report.passes));
    let item_report = ItemReport { job: item.job.clone(), record: record.clone(), warnings, report: report.clone() };
    let text = match serde_json::to_string_pretty(&item_report) {
        Ok(t) => t + "\n",
        Err(e) => return failed(format!("the report does not serialize: {e}")),
    };
    if let Err(e) = sinew_io::write_atomic(&report_path, text.as_bytes()) {
        return failed(e.to_string());
    }
    let _ = std::fs::remove_file(&error_path);
    record
}

/// How [`run_batch`] runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BatchOptions {
    /// Run finished items again.
    pub force: bool,
    /// Items computed at once, each on one thread (0: one per core).
    pub jobs: usize,
}

/// Runs `items` into `dir` (created if missing), `options.jobs` at a time, calling `progress`
/// after each item; returns the records in the items' order. Failed items do not stop the
/// batch. Each item runs on one thread of its own rayon pool (a worker takes the next item when
/// it is done): items, not frames, are the parallel unit, and a result does not depend on the
/// thread count.
pub fn run_batch(
    items: &[Item],
    dir: &Path,
    options: BatchOptions,
    progress: &(dyn Fn(&Record) + Sync),
) -> Result<Vec<Record>, BatchError> {
    use std::sync::Mutex;
    use std::sync::atomic::{AtomicUsize, Ordering};
    std::fs::create_dir_all(dir).map_err(|source| BatchError::OutDir { path: dir.to_owned(), source })?;
    let cores = std::thread::available_parallelism().map_or(1, usize::from);
    let jobs = if options.jobs == 0 { cores } else { options.jobs }.clamp(1, items.len().max(1));
    let next = AtomicUsize::new(0);
    let records: Mutex<Vec<Option<Record>>> = Mutex::new(vec![None; items.len()]);
    std::thread::scope(|scope| {
        for _ in 0..jobs {
            scope.spawn(|| {
                loop {
                    let k = next.fetch_add(1, Ordering::Relaxed);
                    let Some(item) = items.get(k) else { break };
                    let r = run_item(item, dir, options.force, 1);
                    progress(&r);
                    if let Ok(mut all) = records.lock() {
                        all[k] = Some(r);
                    }
                }
            });
        }
    });
    let records = records.into_inner().unwrap_or_else(std::sync::PoisonError::into_inner);
    Ok(records.into_iter().flatten().collect())
}

/// Writes `NAME.csv` and `NAME.json` in `dir` (atomically): one row per record.
pub fn write_summary(dir: &Path, name: &str, records: &[Record]) -> Result<(), sinew_io::ImportError> {
    let mut csv = String::from("id,status,verdict,j,residual_rms,iterations,seconds,output,message\n");
    for r in records {
        let status = match r.status {
            ItemStatus::Done => "done",
            ItemStatus::Skipped => "skipped",
            ItemStatus::Failed => "failed",
        };
        let j = r.j.map_or_else(String::new, |j| format!("{j:.6e}"));
        let rms = r.residual_rms.map_or_else(String::new, |x| format!("{x:.6}"));
        csv.push_str(&format!(
            "{},{status},{},{j},{rms},{},{:.3},{},\"{}\"\n",
            r.id,
            r.verdict,
            r.iterations,
            r.seconds,
            r.output,
            r.message.replace('"', "\"\"")
        ));
    }
    sinew_io::write_atomic(&dir.join(format!("{name}.csv")), csv.as_bytes())?;
    let json = serde_json::to_string_pretty(records).unwrap_or_else(|_| "[]".into()) + "\n";
    sinew_io::write_atomic(&dir.join(format!("{name}.json")), json.as_bytes())
}
