//! A sweep's output directory, crash-safe.
//!
//! ```text
//! DIR/
//!   journal/s<K>of<N>-<run>-w<W>.jsonl   every finished row, one line, written at once
//!   parts/s<K>of<N>-<run>-w<W>-<seq>.parquet
//!                                         the journal's rows every CHUNK_ROWS rows
//!   results.parquet                       (unsharded) or results-<K>-of-<N>.parquet
//!   summary.json, report.png, comparison.rrd   when every case is in
//!   failures/case<id>.rrd                 with --record-failures
//! ```
//!
//! A row is appended to its worker's journal by one `write` as soon as the
//! case finishes, so a process killed with SIGKILL loses only the cases in
//! flight. Every [`CHUNK_ROWS`] rows the journal becomes a Parquet part
//! (written to a temporary file, then renamed) and is truncated. At the end
//! the parts are merged into the shard's results file and removed.
//! `--resume` reads results, parts and journals (a torn last line is
//! dropped), keeps one row per case, and runs only the others.

use super::parquet;
use super::row::{ResultsMeta, Row};
use std::collections::BTreeMap;
use std::fs::{self, File, OpenOptions};
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};

/// Rows per Parquet part.
pub const CHUNK_ROWS: usize = 64;

/// The file name of a shard's results.
pub fn results_name(k: u32, n: u32) -> String {
    if n == 1 {
        "results.parquet".into()
    } else {
        format!("results-{k}-of-{n}.parquet")
    }
}

fn shard_prefix(k: u32, n: u32) -> String {
    format!("s{k}of{n}-")
}

/// Every row found under `dir`: results files, parts and journals, with the
/// metadata of the results files and parts. Rows of files whose
/// fingerprint differs from `fingerprint` (when given) are an error.
#[derive(Debug, Default)]
pub struct Found {
    /// Rows by case id. Where a case is found twice (a resumed shard, a
    /// results file beside its parts, an earlier merge), the first found is
    /// kept: results files before parts before journals, in file-name order;
    /// the copies differ only in `wall_time_s`.
    pub rows: BTreeMap<u64, Row>,
    /// The metadata of the first Parquet file.
    pub meta: Option<ResultsMeta>,
    /// Files read.
    pub files: Vec<PathBuf>,
}

impl Found {
    fn add(&mut self, rows: Vec<Row>) {
        for r in rows {
            self.rows.entry(r.case_id).or_insert(r);
        }
    }

    fn check_meta(&mut self, path: &Path, m: ResultsMeta) -> Result<(), String> {
        match &self.meta {
            Some(have) if have.fingerprint != m.fingerprint => Err(format!(
                "{}: results of another sweep or another version of it (fingerprint {} ≠ {})",
                path.display(),
                m.fingerprint,
                have.fingerprint
            )),
            Some(_) => Ok(()),
            None => {
                self.meta = Some(m);
                Ok(())
            }
        }
    }
}

/// Reads a journal; a torn last line (a write cut by a kill) is dropped.
pub fn read_journal(path: &Path) -> Result<Vec<Row>, String> {
    let f = File::open(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut rows = Vec::new();
    for line in BufReader::new(f).lines() {
        let line = line.map_err(|e| format!("{}: {e}", path.display()))?;
        if let Ok(r) = serde_json::from_str::<Row>(&line) {
            rows.push(r);
        }
    }
    Ok(rows)
}

fn list(dir: &Path, pred: impl Fn(&str) -> bool) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.file_name().and_then(|n| n.to_str()).is_some_and(&pred))
        .collect();
    v.sort();
    v
}

/// Collects every row under `dir` (and one level of sub-directories, for
/// shards written to their own directories). `only_shard` restricts parts
/// and journals to one shard's; `fingerprint` must match every file's.
pub fn collect(
    dir: &Path,
    only_shard: Option<(u32, u32)>,
    fingerprint: Option<&str>,
) -> Result<Found, String> {
    let mut found = Found::default();
    let mut dirs = vec![dir.to_path_buf()];
    if only_shard.is_none() {
        dirs.extend(list(dir, |_| true).into_iter().filter(|p| p.is_dir()));
    }
    let prefix = only_shard.map(|(k, n)| shard_prefix(k, n));
    let own = |n: &str| prefix.as_ref().is_none_or(|p| n.starts_with(p.as_str()));
    for d in &dirs {
        let results = list(d, |n| {
            n.starts_with("results")
                && n.ends_with(".parquet")
                && only_shard.is_none_or(|(k, s)| n == results_name(k, s))
        });
        let parts = list(&d.join("parts"), |n| own(n) && n.ends_with(".parquet"));
        for p in results.iter().chain(&parts) {
            let (m, rows) = parquet::read(p)?;
            if let Some(fp) = fingerprint {
                if m.fingerprint != fp {
                    return Err(format!(
                        "{}: results of another sweep or another version of it (fingerprint {} ≠ {fp})",
                        p.display(),
                        m.fingerprint
                    ));
                }
            }
            found.check_meta(p, m)?;
            found.add(rows);
            found.files.push(p.clone());
        }
        for j in list(&d.join("journal"), |n| own(n) && n.ends_with(".jsonl")) {
            found.add(read_journal(&j)?);
            found.files.push(j);
        }
    }
    Ok(found)
}

/// One worker's writer: journal lines, then Parquet parts.
pub struct ChunkWriter {
    meta: ResultsMeta,
    parts_dir: PathBuf,
    journal_path: PathBuf,
    journal: File,
    stem: String,
    buffered: Vec<Row>,
    chunk: usize,
    seq: u32,
}

impl ChunkWriter {
    /// A writer for worker `w` of run `run` of shard `(k, n)` under `dir`,
    /// writing a part every `chunk` rows.
    pub fn new(
        dir: &Path,
        meta: &ResultsMeta,
        (k, n): (u32, u32),
        run: &str,
        w: usize,
        chunk: usize,
    ) -> Result<Self, String> {
        let stem = format!("{}{run}-w{w}", shard_prefix(k, n));
        let journal_path = dir.join("journal").join(format!("{stem}.jsonl"));
        let journal = OpenOptions::new()
            .create(true)
            .append(true)
            .open(&journal_path)
            .map_err(|e| format!("{}: {e}", journal_path.display()))?;
        Ok(Self {
            meta: meta.clone(),
            parts_dir: dir.join("parts"),
            journal_path,
            journal,
            stem,
            buffered: Vec::with_capacity(chunk.max(1)),
            chunk: chunk.max(1),
            seq: 0,
        })
    }

    /// Appends a finished row (one `write` of one line), and every `chunk`
    /// rows writes a part and empties the journal.
    pub fn push(&mut self, row: Row) -> Result<(), String> {
        let mut line = serde_json::to_vec(&row).map_err(|e| e.to_string())?;
        line.push(b'\n');
        self.journal
            .write_all(&line)
            .map_err(|e| format!("{}: {e}", self.journal_path.display()))?;
        self.buffered.push(row);
        if self.buffered.len() >= self.chunk {
            self.flush()?;
        }
        Ok(())
    }

    /// Writes the buffered rows as a part and truncates the journal.
    pub fn flush(&mut self) -> Result<(), String> {
        if self.buffered.is_empty() {
            return Ok(());
        }
        let p = self
            .parts_dir
            .join(format!("{}-{:05}.parquet", self.stem, self.seq));
        parquet::write(&p, &self.meta, &self.buffered)?;
        self.seq += 1;
        self.buffered.clear();
        // Killed here, the rows are in the part and in the journal: a
        // resume keeps one of each.
        self.journal
            .set_len(0)
            .map_err(|e| format!("{}: {e}", self.journal_path.display()))
    }
}

/// The name of this host (for shard locks).
fn host_name() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .or_else(|_| std::fs::read_to_string("/etc/hostname"))
        .map(|s| s.trim().to_string())
        .unwrap_or_else(|_| "unknown".into())
}

/// A claim on shard `K/N` of a directory: `DIR/lock-s<K>of<N>` holding the
/// host and process id, removed when the shard finishes.
#[derive(Debug)]
pub struct ShardLock {
    path: PathBuf,
}

/// What [`ShardLock::acquire`] found.
#[derive(Debug, PartialEq)]
pub enum LockOutcome {
    /// The shard was free, or its lock was left by a process of this host
    /// that no longer runs (killed): taken.
    Taken,
    /// The lock is held by a process on another host, which may or may not
    /// still run: taken anyway (the caller warns).
    TakenFromOtherHost(String),
}

impl ShardLock {
    /// Claims shard `(k, n)` of `dir`. Refused (`Err`) when a live process
    /// of this host holds it: running a shard twice at once doubles the work.
    pub fn acquire(dir: &Path, (k, n): (u32, u32)) -> Result<(Self, LockOutcome), String> {
        let path = dir.join(format!("lock-{}", shard_prefix(k, n).trim_end_matches('-')));
        let me = (host_name(), std::process::id());
        let mut outcome = LockOutcome::Taken;
        if let Ok(text) = fs::read_to_string(&path) {
            let mut it = text.split_whitespace();
            let (host, pid) = (
                it.next().unwrap_or(""),
                it.next().and_then(|p| p.parse::<u32>().ok()),
            );
            if let Some(pid) = pid {
                // A live dynservo process of this host (a reused pid of
                // another program does not count).
                let alive = fs::read(format!("/proc/{pid}/cmdline"))
                    .is_ok_and(|c| String::from_utf8_lossy(&c).contains("dynservo"));
                if host == me.0 && pid != me.1 && alive {
                    return Err(format!(
                        "shard {k}/{n} is being run by process {pid} on this host ({}); wait for it or stop it",
                        path.display()
                    ));
                }
                if host != me.0 {
                    outcome = LockOutcome::TakenFromOtherHost(format!("process {pid} on {host}"));
                }
            }
        }
        fs::write(&path, format!("{} {}\n", me.0, me.1))
            .map_err(|e| format!("{}: {e}", path.display()))?;
        Ok((Self { path }, outcome))
    }

    /// Releases the claim.
    pub fn release(self) {
        let _ = fs::remove_file(&self.path);
    }
}

/// Creates the directory layout (idempotent).
pub fn create_dirs(dir: &Path) -> Result<(), String> {
    for d in [dir.to_path_buf(), dir.join("parts"), dir.join("journal")] {
        fs::create_dir_all(&d).map_err(|e| format!("{}: {e}", d.display()))?;
    }
    Ok(())
}

/// Whether `dir` already holds results, parts or journals of shard `k/n`
/// (or, when `None`, of any shard).
pub fn has_results(dir: &Path, shard: Option<(u32, u32)>) -> bool {
    let prefix = shard.map(|(k, n)| shard_prefix(k, n));
    let own = |n: &str| prefix.as_ref().is_none_or(|p| n.starts_with(p.as_str()));
    let any_results = !list(dir, |n| {
        n.ends_with(".parquet") && shard.is_none_or(|(k, s)| n == results_name(k, s))
    })
    .is_empty();
    let nonempty = |p: &PathBuf| fs::metadata(p).is_ok_and(|m| m.len() > 0);
    any_results
        || !list(&dir.join("parts"), |n| own(n)).is_empty()
        || list(&dir.join("journal"), |n| own(n)).iter().any(nonempty)
}

/// The shard count `N` of a `results-K-of-N.parquet` file's name.
pub fn shard_count_of(path: &Path) -> Option<u32> {
    let n = path.file_name()?.to_str()?;
    let n = n.strip_prefix("results-")?.strip_suffix(".parquet")?;
    n.split_once("-of-")?.1.parse().ok()
}

/// The shard counts `N` of the `results-K-of-N.parquet` files in `dir`.
pub fn shard_counts(dir: &Path) -> Vec<u32> {
    let mut v: Vec<u32> = list(dir, |n| n.starts_with("results-"))
        .iter()
        .filter_map(|p| shard_count_of(p))
        .collect();
    v.sort_unstable();
    v.dedup();
    v
}

/// Merges the rows into `path` and removes the parts and journals of shard
/// `k/n` under `dir` (they are all in `path` now).
pub fn finish_shard(
    dir: &Path,
    path: &Path,
    meta: &ResultsMeta,
    rows: &[Row],
    k: u32,
    n: u32,
) -> Result<(), String> {
    parquet::write(path, meta, rows)?;
    let prefix = shard_prefix(k, n);
    for p in list(&dir.join("parts"), |f| f.starts_with(&prefix))
        .into_iter()
        .chain(list(&dir.join("journal"), |f| f.starts_with(&prefix)))
    {
        let _ = fs::remove_file(p);
    }
    // Other shards may share the directory and still be writing.
    if n == 1 {
        for d in ["parts", "journal"] {
            let _ = fs::remove_dir(dir.join(d));
        }
    }
    Ok(())
}
