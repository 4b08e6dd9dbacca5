//! `dynservo sweep`, `sweep merge`, `sweep report`, and `validate` of a
//! sweep file.

use super::args::{SweepAction, SweepArgs};
use crate::run::RunError;
use crate::scenario::InputError;
use crate::study::{self, outputs, store, Plan, SweepOptions};
use std::path::{Path, PathBuf};

/// Most worker threads `--jobs` may ask for: each holds a robot experiment
/// (images, textures, physics), so an unbounded count is unbounded memory.
pub const MAX_JOBS: usize = 1024;

/// Whether `name` is a built-in sweep or a file holding a `[sweep]` table.
pub fn is_sweep(name: &str) -> bool {
    study::builtin::get(name).is_some()
        || std::fs::read_to_string(name).is_ok_and(|t| study::file::is_sweep_text(&t))
}

/// `dynservo validate` of a sweep: the file, its bases, every axis value,
/// and how many cases are refused combinations.
pub fn validate(name: &str) -> Result<(), RunError> {
    let plan = Plan::new(study::load_sweep(name)?)?;
    // Every case's scenario is made and checked (the first 10 000).
    let checked = plan.len().min(10_000);
    let refused: Vec<(u64, String)> = (0..checked)
        .filter_map(|i| plan.scenario(i).err().map(|e| (i, e)))
        .collect();
    println!(
        "{}: ok ({}: {} cases, {} cells × {} samples × {} repeats)",
        plan.sweep().source,
        plan.file().sweep.name,
        plan.len(),
        plan.cells(),
        plan.file().sweep.samples,
        plan.file().sweep.repeats
    );
    if let Some((i, e)) = refused.first() {
        println!(
            "{} case(s) are refused combinations and will be error rows; the first, case {i}: {e}",
            refused.len()
        );
    }
    if checked < plan.len() {
        println!("(the first {checked} cases checked)");
    }
    Ok(())
}

fn parse_shard(s: &str) -> Result<(u32, u32), RunError> {
    let bad = || {
        RunError::Input(InputError::plain(
            "--shard",
            format!("expected K/N with 1 ≤ K ≤ N (got `{s}`)"),
        ))
    };
    let (k, n) = s.split_once('/').ok_or_else(bad)?;
    let (k, n): (u32, u32) = (
        k.trim().parse().map_err(|_| bad())?,
        n.trim().parse().map_err(|_| bad())?,
    );
    if k == 0 || n == 0 || k > n {
        return Err(bad());
    }
    Ok((k, n))
}

fn print_groups(meta: &study::ResultsMeta, rows: &[study::Row]) {
    let s = outputs::summarize(meta, rows);
    let w = s
        .groups
        .iter()
        .map(|g| g.group.chars().count())
        .max()
        .unwrap_or(5)
        .max(5);
    println!(
        "{:<w$}  {:>6}  {:>9}  {:>7}  {:>14}  {:>12}",
        "group", "cases", "converged", "rate", "median t<2° s", "median final°"
    );
    for g in &s.groups {
        let f = |v: Option<f64>, p: usize| v.map_or("-".into(), |x| format!("{x:.p$}"));
        println!(
            "{:<w$}  {:>6}  {:>9}  {:>6.1}%  {:>14}  {:>12}",
            g.group,
            g.cases,
            g.converged,
            100.0 * g.success_rate,
            f(g.median_time_to_2deg_s, 2),
            f(g.median_final_angle_deg, 3)
        );
    }
}

fn outputs_line(dir: &Path) {
    println!(
        "summary: {}  report: {}  comparison: {}",
        dir.join("summary.json").display(),
        dir.join("report.png").display(),
        dir.join("comparison.rrd").display()
    );
}

/// `dynservo sweep …`.
pub fn sweep(a: &SweepArgs) -> Result<(), RunError> {
    match &a.action {
        Some(SweepAction::Merge { dir }) => return merge(dir),
        Some(SweepAction::Report { dir }) => return report(dir),
        None => {}
    }
    if a.list {
        for (name, text) in study::builtin::BUILTIN {
            let d = study::file::parse_sweep(text, name)
                .map(|f| f.sweep.description)
                .unwrap_or_else(|e| format!("(invalid: {e})"));
            println!("{name:<20} {d}");
        }
        return Ok(());
    }
    let Some(name) = &a.sweep else {
        return Err(RunError::Input(InputError::plain(
            "dynservo sweep",
            format!(
                "name a sweep (built-in: {}) or a sweep file, or use --list",
                study::builtin::names().join(", ")
            ),
        )));
    };
    let plan = Plan::new(study::load_sweep(name)?)?;
    let shard = a
        .shard
        .as_deref()
        .map(parse_shard)
        .transpose()?
        .unwrap_or((1, 1));
    let jobs = match a.jobs {
        Some(j) if !(1..=MAX_JOBS).contains(&j) => {
            return Err(RunError::Input(InputError::plain(
                "--jobs",
                format!("must be between 1 and {MAX_JOBS} (got {j})"),
            )));
        }
        Some(j) => j,
        None => std::thread::available_parallelism().map_or(1, |n| n.get()),
    };
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("sweeps").join(&plan.file().sweep.name));
    let opts = SweepOptions {
        jobs,
        shard,
        out: out.clone(),
        resume: a.resume,
        record_failures: a.record_failures,
        quiet: a.quiet,
        chunk_rows: a.chunk_rows,
    };
    let o = study::run_sweep(&plan, &opts)?;
    println!(
        "sweep {}: shard {}/{}: {} cases, ran {} in {:.1} s ({:.1} runs/s on {} jobs; {} builds, {} reuses), converged {}, errors {}",
        plan.file().sweep.name,
        shard.0,
        shard.1,
        o.shard_cases,
        o.ran,
        o.wall_s,
        o.rate,
        jobs,
        o.builds,
        o.reuses,
        o.converged,
        o.errors
    );
    println!("results: {}", o.results.display());
    if o.complete {
        if !a.quiet {
            let (meta, rows) = study::parquet::read(&o.results).map_err(RunError::Failed)?;
            print_groups(&meta, &rows);
        }
        outputs_line(&out);
    } else if shard.1 > 1 {
        println!(
            "shard done; when every shard is: dynservo sweep merge {}",
            out.display()
        );
    }
    if !o.failure_recordings.is_empty() {
        println!(
            "recordings of {} failed case(s) in {}",
            o.failure_recordings.len(),
            out.join("failures").display()
        );
    }
    Ok(())
}

/// Checks that every file `merge` or `report` writes into `dir` can be
/// written (bad input otherwise, before any work).
fn check_outputs(dir: &Path, results: bool) -> Result<(), RunError> {
    let files = [
        ("results.parquet", "the merged results"),
        ("summary.json", "the summary"),
        ("report.png", "the report"),
        ("comparison.rrd", "the comparison recording"),
    ];
    for (f, what) in files.iter().skip(usize::from(!results)) {
        crate::run::check_output(&dir.join(f), what, false)?;
    }
    Ok(())
}

fn merge(dir: &Path) -> Result<(), RunError> {
    let src = dir.display().to_string();
    if !dir.is_dir() {
        return Err(RunError::Input(InputError::plain(&src, "not a directory")));
    }
    check_outputs(dir, true)?;
    let found =
        store::collect(dir, None, None).map_err(|e| RunError::Input(InputError::plain(&src, e)))?;
    let Some(meta) = found.meta.clone() else {
        return Err(RunError::Input(InputError::plain(
            &src,
            "no sweep results (results*.parquet or parts) found",
        )));
    };
    let rows: Vec<study::Row> = found.rows.values().cloned().collect();
    let path = dir.join("results.parquet");
    study::parquet::write(&path, &meta, &rows).map_err(RunError::Failed)?;
    println!(
        "merged {} file(s): {} of {} cases into {}",
        found.files.len(),
        rows.len(),
        meta.cases,
        path.display()
    );
    if rows.len() as u64 == meta.cases {
        outputs::write_all(dir, &meta, &rows).map_err(RunError::Failed)?;
        print_groups(&meta, &rows);
        outputs_line(dir);
        Ok(())
    } else {
        let missing: Vec<u64> = (0..meta.cases)
            .filter(|i| !found.rows.contains_key(i))
            .collect();
        Err(RunError::Failed(missing_message(&missing, &found.files)))
    }
}

/// Which cases are missing, and for each shard count seen in the files'
/// names (`results-K-of-N.parquet`), which shards to (re)run.
fn missing_message(missing: &[u64], files: &[PathBuf]) -> String {
    let mut counts: Vec<u64> = files
        .iter()
        .filter_map(|p| store::shard_count_of(p).map(u64::from))
        .collect();
    counts.sort_unstable();
    counts.dedup();
    let ids: Vec<String> = missing.iter().take(20).map(|i| i.to_string()).collect();
    let more = if missing.len() > 20 { ", …" } else { "" };
    let mut m = format!(
        "{} case(s) missing (case_id {}{more})",
        missing.len(),
        ids.join(", ")
    );
    for n in counts {
        let mut shards: Vec<u64> = missing.iter().map(|i| i % n + 1).collect();
        shards.dedup();
        shards.sort_unstable();
        shards.dedup();
        let list: Vec<String> = shards.iter().map(|k| format!("{k}/{n}")).collect();
        m.push_str(&format!(
            "; with {n} shards, run (or --resume) shard {}",
            list.join(", ")
        ));
    }
    m + "; then merge again"
}

fn report(dir: &Path) -> Result<(), RunError> {
    let path = dir.join("results.parquet");
    let (meta, rows) = study::parquet::read(&path)
        .map_err(|e| RunError::Input(InputError::plain(path.display().to_string(), e)))?;
    check_outputs(dir, false)?;
    outputs::write_all(dir, &meta, &rows).map_err(RunError::Failed)?;
    print_groups(&meta, &rows);
    outputs_line(dir);
    Ok(())
}
