//! `dynservo sweep`: the cases of a shard on N worker threads, each row
//! journalled as it finishes, a progress line, then the shard's results
//! file and, when the sweep is whole, its summary, report and comparison.

use super::exec::Worker;
use super::plan::Plan;
use super::row::{ResultsMeta, Row};
use super::store::{self, ChunkWriter};
use crate::run::RunError;
use crate::scenario::InputError;
use std::io::{IsTerminal, Write};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// How a sweep runs.
#[derive(Debug, Clone)]
pub struct SweepOptions {
    /// Worker threads (≥ 1).
    pub jobs: usize,
    /// Shard `K/N`, 1-based.
    pub shard: (u32, u32),
    /// Output directory.
    pub out: PathBuf,
    /// Run only the cases missing from `out`.
    pub resume: bool,
    /// Keep a recording of each case that did not converge.
    pub record_failures: bool,
    /// No progress output.
    pub quiet: bool,
    /// Rows per Parquet part (default [`store::CHUNK_ROWS`]).
    pub chunk_rows: usize,
}

/// What a sweep did.
#[derive(Debug, Clone)]
pub struct SweepOutcome {
    /// The shard's results file.
    pub results: PathBuf,
    /// Cases of the shard.
    pub shard_cases: usize,
    /// Cases run now (the others were already in `out`).
    pub ran: usize,
    /// Rows of the shard that converged.
    pub converged: usize,
    /// Rows of the shard whose case could not run.
    pub errors: usize,
    /// Wall time of this invocation's cases, s.
    pub wall_s: f64,
    /// Cases per second over this invocation.
    pub rate: f64,
    /// Experiments built and reused by the workers.
    pub builds: u64,
    /// Cases that reused a built experiment.
    pub reuses: u64,
    /// Whether the whole sweep is in (unsharded); then summary, report and
    /// comparison were written.
    pub complete: bool,
    /// Recordings of failed cases.
    pub failure_recordings: Vec<PathBuf>,
}

/// The results metadata of a plan.
pub fn meta_of(plan: &Plan) -> ResultsMeta {
    let f = plan.file();
    ResultsMeta {
        sweep: f.sweep.name.clone(),
        description: f.sweep.description.clone(),
        fingerprint: format!("{:016x}", plan.fingerprint()),
        cases: plan.len(),
        columns: plan.columns().to_vec(),
        report: f.report.clone(),
        x: f.report_x(),
    }
}

fn panic_message(p: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = p.downcast_ref::<&str>() {
        s.to_string()
    } else if let Some(s) = p.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown panic".into()
    }
}

fn eta(secs: f64) -> String {
    if !secs.is_finite() {
        return "--:--".into();
    }
    let s = secs.round() as u64;
    if s >= 3600 {
        format!("{}:{:02}:{:02}", s / 3600, s / 60 % 60, s % 60)
    } else {
        format!("{}:{:02}", s / 60, s % 60)
    }
}

/// The progress line: count, rate, ETA.
fn progress_line(
    name: &str,
    done: usize,
    total: usize,
    conv: usize,
    errs: usize,
    secs: f64,
) -> String {
    let rate = done as f64 / secs.max(1e-9);
    let left = (total - done.min(total)) as f64 / rate;
    let width = 24;
    let filled = (done * width).checked_div(total).unwrap_or(width);
    format!(
        "{name} [{}{}] {done}/{total} {:5.1} runs/s ETA {} converged {conv} errors {errs}",
        "#".repeat(filled),
        "-".repeat(width - filled),
        rate,
        eta(if done == 0 { f64::NAN } else { left })
    )
}

/// Peak resident memory of this process, MB (Linux; none elsewhere).
pub fn peak_rss_mb() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

/// Runs the cases of shard `opts.shard` of `plan` into `opts.out`.
pub fn run_sweep(plan: &Plan, opts: &SweepOptions) -> Result<SweepOutcome, RunError> {
    let (k, n) = opts.shard;
    let dir = &opts.out;
    let src = dir.display().to_string();
    let input = |m: String| RunError::Input(InputError::plain(&src, m));
    let failed = |m: String| RunError::Failed(m);
    if dir.is_file() {
        return Err(input("--out must be a directory".into()));
    }
    if !opts.resume && store::has_results(dir, Some((k, n))) {
        return Err(input(format!(
            "already holds results of shard {k}/{n}: use --resume to complete them, or another --out"
        )));
    }
    // Shards of another count in the same directory would be merged with
    // these: say so (the rows are the same; the work may be done twice).
    let other_counts = store::shard_counts(dir)
        .into_iter()
        .filter(|&m| m != n)
        .collect::<Vec<_>>();
    if !other_counts.is_empty() && !opts.quiet {
        eprintln!(
            "warning: {} also holds results sharded {} way(s); merge keeps one row per case",
            dir.display(),
            other_counts
                .iter()
                .map(|m| m.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    // Everything that can refuse the directory comes before anything is
    // written into it.
    let meta = meta_of(plan);
    let done = if opts.resume {
        store::collect(dir, Some((k, n)), Some(&meta.fingerprint)).map_err(input)?
    } else {
        store::Found::default()
    };
    store::create_dirs(dir).map_err(input)?;
    let (lock, claimed) = store::ShardLock::acquire(dir, (k, n)).map_err(input)?;
    if let store::LockOutcome::TakenFromOtherHost(who) = &claimed {
        eprintln!(
            "warning: shard {k}/{n} was claimed by {who}; if it still runs, both run the same cases (the merge keeps one row each)"
        );
    }
    let mut todo: Vec<u64> = plan
        .shard(k, n)
        .filter(|i| !done.rows.contains_key(i))
        .collect();
    // Cases of one repeat share a scene seed, hence a built experiment:
    // run them together (the order does not change any row).
    let repeats = plan.file().sweep.repeats.max(1) as u64;
    todo.sort_by_key(|&i| (i % repeats, i));
    let shard_cases = plan.shard(k, n).count();
    let run_token = format!(
        "{}-{}",
        std::process::id(),
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_micros())
    );
    let jobs = opts.jobs.clamp(1, todo.len().max(1));
    let next = AtomicUsize::new(0);
    let finished = AtomicUsize::new(0);
    let conv = AtomicUsize::new(0);
    let errs = AtomicUsize::new(0);
    let stop = AtomicBool::new(false);
    let first_error: Mutex<Option<String>> = Mutex::new(None);
    let failures: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());
    let counts: Mutex<(u64, u64)> = Mutex::new((0, 0));
    // Panics inside a case are caught and become its error; keep the
    // default hook from printing them over the progress line.
    let hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    let t0 = Instant::now();
    let tty = std::io::stderr().is_terminal();
    std::thread::scope(|s| {
        for w in 0..jobs {
            let (next, finished, conv, errs, stop) = (&next, &finished, &conv, &errs, &stop);
            let (first_error, failures, counts, todo, meta) =
                (&first_error, &failures, &counts, &todo, &meta);
            let token = run_token.clone();
            s.spawn(move || {
                let fail = |m: String| {
                    first_error
                        .lock()
                        .expect("no panic holds it")
                        .get_or_insert(m);
                    stop.store(true, Ordering::SeqCst);
                };
                let mut writer =
                    match ChunkWriter::new(dir, meta, (k, n), &token, w, opts.chunk_rows) {
                        Ok(wr) => wr,
                        Err(e) => return fail(e),
                    };
                let mut worker = Worker::default();
                while !stop.load(Ordering::SeqCst) {
                    let i = next.fetch_add(1, Ordering::SeqCst);
                    let Some(&index) = todo.get(i) else { break };
                    let row = match catch_unwind(AssertUnwindSafe(|| {
                        fault_injection(index);
                        worker.run_case(plan, index)
                    })) {
                        Ok(r) => r,
                        Err(p) => {
                            worker.forget();
                            panic_row(plan, index, &panic_message(p.as_ref()))
                        }
                    };
                    if opts.record_failures && !row.converged {
                        let rec =
                            catch_unwind(AssertUnwindSafe(|| record_failure(plan, index, dir)));
                        if let Ok(Some(p)) = rec {
                            failures.lock().expect("no panic holds it").push(p);
                        }
                    }
                    if row.converged {
                        conv.fetch_add(1, Ordering::SeqCst);
                    }
                    if row.error.is_some() {
                        errs.fetch_add(1, Ordering::SeqCst);
                    }
                    if let Err(e) = writer.push(row) {
                        return fail(e);
                    }
                    finished.fetch_add(1, Ordering::SeqCst);
                }
                if let Err(e) = writer.flush() {
                    fail(e);
                }
                let mut c = counts.lock().expect("no panic holds it");
                c.0 += worker.builds;
                c.1 += worker.reuses;
            });
        }
        // Progress on stderr: a bar on a terminal, a line every 5 s otherwise.
        let total = todo.len();
        let mut last_line = Instant::now();
        loop {
            let d = finished.load(Ordering::SeqCst);
            let all = d >= total || stop.load(Ordering::SeqCst);
            if !opts.quiet {
                let line = progress_line(
                    &meta.sweep,
                    d,
                    total,
                    conv.load(Ordering::SeqCst),
                    errs.load(Ordering::SeqCst),
                    t0.elapsed().as_secs_f64(),
                );
                if tty {
                    eprint!("\r{line}\x1b[K");
                    let _ = std::io::stderr().flush();
                } else if last_line.elapsed() >= Duration::from_secs(5) || (all && total > 0) {
                    eprintln!("{line}");
                    last_line = Instant::now();
                }
            }
            if all {
                break;
            }
            std::thread::sleep(Duration::from_millis(if tty { 200 } else { 100 }));
        }
        if tty && !opts.quiet {
            eprintln!();
        }
    });
    std::panic::set_hook(hook);
    let wall_s = t0.elapsed().as_secs_f64();
    if let Some(e) = first_error.into_inner().expect("no panic holds it") {
        return Err(failed(format!("sweep stopped: {e}")));
    }
    // The shard's rows: everything journalled, in parts or resumed.
    let found = store::collect(dir, Some((k, n)), Some(&meta.fingerprint)).map_err(failed)?;
    let rows: Vec<Row> = found.rows.into_values().collect();
    let results = dir.join(store::results_name(k, n));
    store::finish_shard(dir, &results, &meta, &rows, k, n).map_err(failed)?;
    lock.release();
    let complete = n == 1 && rows.len() as u64 == plan.len();
    if complete {
        super::outputs::write_all(dir, &meta, &rows).map_err(failed)?;
    }
    let (builds, reuses) = counts.into_inner().expect("no panic holds it");
    let ran = finished.into_inner();
    Ok(SweepOutcome {
        results,
        shard_cases,
        ran,
        converged: rows.iter().filter(|r| r.converged).count(),
        errors: rows.iter().filter(|r| r.error.is_some()).count(),
        wall_s,
        rate: ran as f64 / wall_s.max(1e-9),
        builds,
        reuses,
        complete,
        failure_recordings: failures.into_inner().expect("no panic holds it"),
    })
}

/// Test hook: `DYNSERVO_FAULT_PANIC_CASE=<id>` makes case `<id>` panic, to
/// check that a panic is caught at the case boundary and the sweep goes on.
fn fault_injection(index: u64) {
    if let Ok(v) = std::env::var("DYNSERVO_FAULT_PANIC_CASE") {
        if v.trim().parse() == Ok(index) {
            panic!("fault injected in case {index} (DYNSERVO_FAULT_PANIC_CASE)");
        }
    }
}

/// Runs every case of `plan` on `jobs` threads without writing anything
/// (benchmarks): the rows by case id.
pub fn run_in_memory(plan: &Plan, jobs: usize) -> Vec<Row> {
    let next = AtomicUsize::new(0);
    let rows: Mutex<Vec<Row>> = Mutex::new(Vec::with_capacity(plan.len() as usize));
    std::thread::scope(|s| {
        for _ in 0..jobs.max(1) {
            s.spawn(|| {
                let mut worker = Worker::default();
                loop {
                    let i = next.fetch_add(1, Ordering::SeqCst) as u64;
                    if i >= plan.len() {
                        break;
                    }
                    let row = worker.run_case(plan, i);
                    rows.lock().expect("no panic holds it").push(row);
                }
            });
        }
    });
    let mut rows = rows.into_inner().expect("no panic holds it");
    rows.sort_by_key(|r| r.case_id);
    rows
}

/// The row of a case whose run panicked.
fn panic_row(plan: &Plan, index: u64, msg: &str) -> Row {
    let mut row = super::exec::empty_row(plan, &plan.case(index));
    row.error = Some(format!("panic: {msg}"));
    row
}

/// Re-runs a case that did not converge with a recording (the runs are
/// deterministic: the recording shows the run of the row).
fn record_failure(plan: &Plan, index: u64, dir: &Path) -> Option<PathBuf> {
    let loaded = plan.scenario(index).ok()?;
    let fdir = dir.join("failures");
    std::fs::create_dir_all(&fdir).ok()?;
    let out = fdir.join(format!("case{index:06}.rrd"));
    let opts = crate::run::RunOptions {
        out: Some(out.clone()),
        ..Default::default()
    };
    crate::run::run_scenario(&loaded, &opts, |_| {}).ok()?;
    Some(out)
}
