//! `dynservo sweep`: shards merged equal one unsharded run, a SIGKILLed
//! sweep resumed has every case once, bad input exits 2, a panicking case
//! is an error row, failures are recorded, and the built-in stability sweep
//! finds the λτc = 1 boundary.

use crate::common::{dynservo, tmpdir};
use dynservo::study::{parquet, Row};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// A robot sweep small enough for tests: 2 laws × 6 random starts, short runs.
const ROBOT: &str = r#"
[sweep]
name = "t-robot"
base = "robot-vel22-discrete"
seed = 11
samples = 6
set = { "control.iterations" = 12, "control.stop_when_converged" = false }
[[grid]]
fields = ["law.name", "estimator.method"]
values = [["vel22", "affine"], ["foe", "foe"]]
[[random]]
field = "robot_loop.offset_deg"
misalignment_deg = [5.0, 50.0]
"#;

fn write(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.display().to_string()
}

fn ok(out: &std::process::Output) -> String {
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// The rows of a results file, wall time cleared (the one column that
/// differs between runs).
fn rows(path: &Path) -> Vec<Row> {
    let (_, mut rows) = parquet::read(path).unwrap();
    for r in &mut rows {
        r.wall_time_s = 0.0;
    }
    rows.sort_by_key(|r| r.case_id);
    rows
}

#[test]
fn three_shards_merged_equal_one_unsharded_run() {
    let d = tmpdir("sweep-shards");
    let f = write(&d, "s.toml", ROBOT);
    let whole = d.join("whole");
    ok(&dynservo(
        &[
            "sweep",
            &f,
            "--out",
            whole.to_str().unwrap(),
            "--jobs",
            "2",
            "--quiet",
        ],
        &d,
    ));
    let reference = rows(&whole.join("results.parquet"));
    assert_eq!(reference.len(), 12);
    assert_eq!(
        reference.iter().map(|r| r.case_id).collect::<Vec<_>>(),
        (0..12).collect::<Vec<_>>()
    );
    // Not constant: the starts differ, and so do the outcomes.
    let finals: std::collections::BTreeSet<u64> = reference
        .iter()
        .map(|r| r.final_angle_deg.unwrap().to_bits())
        .collect();
    assert_eq!(finals.len(), 12);
    assert!(reference.iter().all(|r| r.error.is_none()));
    for name in ["summary.json", "report.png", "comparison.rrd"] {
        assert!(whole.join(name).is_file(), "{name}");
    }
    // Three shards as separate processes at once, into one directory.
    let shards = d.join("shards");
    let children: Vec<_> = (1..=3)
        .map(|k| {
            Command::new(env!("CARGO_BIN_EXE_dynservo"))
                .args([
                    "sweep",
                    &f,
                    "--out",
                    shards.to_str().unwrap(),
                    "--jobs",
                    "1",
                    "--quiet",
                ])
                .args(["--shard", &format!("{k}/3")])
                .current_dir(&d)
                .stdout(Stdio::piped())
                .stderr(Stdio::piped())
                .spawn()
                .unwrap()
        })
        .collect();
    for c in children {
        ok(&c.wait_with_output().unwrap());
    }
    for k in 1..=3 {
        let part = rows(&shards.join(format!("results-{k}-of-3.parquet")));
        assert!(part.iter().all(|r| r.case_id % 3 == k - 1));
        assert_eq!(part.len(), 4);
    }
    assert!(
        !shards.join("summary.json").exists(),
        "a shard is not the whole sweep"
    );
    let out = ok(&dynservo(&["sweep", "merge", shards.to_str().unwrap()], &d));
    assert!(out.contains("12 of 12 cases"), "{out}");
    assert_eq!(rows(&shards.join("results.parquet")), reference);
    assert!(shards.join("report.png").is_file());
    // Merging again (the merged file now sits beside the shards) is the same.
    ok(&dynservo(&["sweep", "merge", shards.to_str().unwrap()], &d));
    assert_eq!(rows(&shards.join("results.parquet")), reference);
}

fn journalled(dir: &Path) -> usize {
    let mut n = 0;
    for sub in ["journal", "parts"] {
        for e in std::fs::read_dir(dir.join(sub))
            .into_iter()
            .flatten()
            .flatten()
        {
            let p = e.path();
            if p.extension().is_some_and(|x| x == "jsonl") {
                n += std::fs::read_to_string(&p)
                    .unwrap_or_default()
                    .lines()
                    .count();
            } else if p.extension().is_some_and(|x| x == "parquet") {
                n += parquet::read(&p).map(|(_, r)| r.len()).unwrap_or(0);
            }
        }
    }
    n
}

#[test]
fn sigkilled_sweep_resumes_with_every_case_once() {
    let d = tmpdir("sweep-kill");
    let text = ROBOT
        .replace("samples = 6", "samples = 12")
        .replace("\"control.iterations\" = 12", "\"control.iterations\" = 20");
    let f = write(&d, "s.toml", &text);
    let reference_dir = d.join("reference");
    ok(&dynservo(
        &[
            "sweep",
            &f,
            "--out",
            reference_dir.to_str().unwrap(),
            "--quiet",
        ],
        &d,
    ));
    let reference = rows(&reference_dir.join("results.parquet"));
    assert_eq!(reference.len(), 24);

    let out = d.join("killed");
    let mut child = Command::new(env!("CARGO_BIN_EXE_dynservo"))
        .args([
            "sweep",
            &f,
            "--out",
            out.to_str().unwrap(),
            "--jobs",
            "2",
            "--quiet",
        ])
        .args(["--chunk-rows", "3"])
        .current_dir(&d)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // Kill (SIGKILL) once some rows are journalled and some parts written.
    let t0 = Instant::now();
    while journalled(&out) < 8 {
        assert!(t0.elapsed() < Duration::from_secs(120), "no progress");
        assert!(
            child.try_wait().unwrap().is_none(),
            "finished before the kill"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    // The shard is claimed: a second process on it is refused while the
    // first runs.
    let twice = dynservo(
        &["sweep", &f, "--out", out.to_str().unwrap(), "--resume"],
        &d,
    );
    assert_eq!(twice.status.code(), Some(2));
    let err = String::from_utf8_lossy(&twice.stderr);
    assert!(err.contains("is being run by process"), "{err}");
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(
        out.join("lock-s1of1").exists(),
        "a killed run leaves its claim"
    );
    assert!(!out.join("results.parquet").exists());
    let before = journalled(&out);
    assert!(before < 24, "{before}");
    let parts = std::fs::read_dir(out.join("parts")).unwrap().count();
    assert!(parts >= 1, "the kill came before any part was written");
    // Without --resume the directory is refused.
    let refused = dynservo(&["sweep", &f, "--out", out.to_str().unwrap()], &d);
    assert_eq!(refused.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&refused.stderr).contains("--resume"));
    // --resume runs only the missing cases.
    let stdout = ok(&dynservo(
        &[
            "sweep",
            &f,
            "--out",
            out.to_str().unwrap(),
            "--resume",
            "--quiet",
        ],
        &d,
    ));
    let distinct_before = {
        let found = dynservo::study::store::collect(&out, Some((1, 1)), None);
        // After the resume the shard's parts are merged away: count from the reference.
        found.map(|f| f.rows.len()).unwrap_or(0)
    };
    assert_eq!(distinct_before, 24);
    let ran: usize = stdout
        .split("ran ")
        .nth(1)
        .and_then(|s| s.split_whitespace().next())
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("{stdout}"));
    assert!(
        ran <= 24 - 8 && ran >= 24 - before,
        "ran {ran}, {before} journalled"
    );
    let resumed = rows(&out.join("results.parquet"));
    assert_eq!(
        resumed, reference,
        "every case exactly once, with the numbers of an unbroken run"
    );
    assert!(!out.join("journal").exists() && !out.join("parts").exists());
    assert!(!out.join("lock-s1of1").exists(), "released at the end");
}

fn bad(dir: &Path, args: &[&str], expect: &[&str]) {
    let out = dynservo(args, dir);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
    assert!(!err.contains("panicked"), "{err}");
    for e in expect {
        assert!(err.contains(e), "{args:?}: expected {e:?} in {err:?}");
    }
}

#[test]
fn bad_sweep_input_exits_2_located() {
    let d = tmpdir("sweep-bad");
    let typo = write(
        &d,
        "typo.toml",
        &ROBOT.replace("\"law.name\"", "\"law.nam\""),
    );
    bad(
        &d,
        &["sweep", &typo],
        &["typo.toml:10:11:", "grid[0].values[0]", "nam"],
    );
    bad(&d, &["validate", &typo], &["typo.toml:10:11:"]);
    let unknown = write(
        &d,
        "unknown.toml",
        &ROBOT.replace("samples = 6", "samples = 6\nsample = 3"),
    );
    bad(&d, &["sweep", &unknown], &["unknown.toml:7:1", "sample"]);
    let no_random = write(
        &d,
        "norandom.toml",
        "[sweep]\nname = \"x\"\nbase = \"robot-foe\"\nsamples = 3\n",
    );
    bad(
        &d,
        &["sweep", &no_random],
        &["norandom.toml:4:", "sweep.samples"],
    );
    let base = write(
        &d,
        "base.toml",
        &ROBOT.replace("robot-vel22-discrete", "no-such"),
    );
    bad(&d, &["sweep", &base], &["base.toml:4:", "no-such"]);
    let f = write(&d, "s.toml", ROBOT);
    for s in ["0/3", "4/3", "x", "1/0"] {
        bad(&d, &["sweep", &f, "--shard", s], &["--shard"]);
    }
    bad(&d, &["sweep", &f, "--jobs", "0"], &["--jobs"]);
    bad(&d, &["sweep", "no-such-sweep"], &["basin-robot"]);
    bad(
        &d,
        &["sweep", "merge", d.join("empty").to_str().unwrap()],
        &["not a directory"],
    );
    std::fs::create_dir_all(d.join("empty")).unwrap();
    bad(
        &d,
        &["sweep", "merge", d.join("empty").to_str().unwrap()],
        &["no sweep results"],
    );
    bad(
        &d,
        &["sweep", "report", d.join("empty").to_str().unwrap()],
        &["results.parquet"],
    );
    // Results of one file are not resumed by another.
    let out = d.join("out");
    let one = write(&d, "one.toml", &ROBOT.replace("samples = 6", "samples = 1"));
    ok(&dynservo(
        &["sweep", &one, "--out", out.to_str().unwrap(), "--quiet"],
        &d,
    ));
    let other = write(
        &d,
        "other.toml",
        &ROBOT.replace("samples = 6", "samples = 2"),
    );
    let before: Vec<_> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    bad(
        &d,
        &["sweep", &other, "--out", out.to_str().unwrap(), "--resume"],
        &["fingerprint"],
    );
    let after: Vec<_> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(before, after, "a refused resume leaves no file behind");
    // A refused sweep file creates no output directory.
    let fresh = d.join("never");
    bad(
        &d,
        &["sweep", &typo, "--out", fresh.to_str().unwrap()],
        &["typo.toml"],
    );
    bad(
        &d,
        &[
            "sweep",
            &f,
            "--shard",
            "9/3",
            "--out",
            fresh.to_str().unwrap(),
        ],
        &["--shard"],
    );
    assert!(!fresh.exists());
}

#[test]
fn a_panicking_case_is_an_error_row_and_the_sweep_goes_on() {
    let d = tmpdir("sweep-panic");
    let f = write(&d, "s.toml", &ROBOT.replace("samples = 6", "samples = 2"));
    let out = d.join("out");
    let o = Command::new(env!("CARGO_BIN_EXE_dynservo"))
        .args(["sweep", &f, "--out", out.to_str().unwrap(), "--quiet"])
        .env("DYNSERVO_FAULT_PANIC_CASE", "1")
        .current_dir(&d)
        .output()
        .unwrap();
    ok(&o);
    let rows = rows(&out.join("results.parquet"));
    assert_eq!(rows.len(), 4);
    for r in &rows {
        if r.case_id == 1 {
            assert_eq!(r.status, "error");
            let e = r.error.as_deref().unwrap();
            assert!(e.starts_with("panic: fault injected in case 1"), "{e}");
        } else {
            assert!(r.error.is_none() && r.final_angle_deg.is_some(), "{r:?}");
        }
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["errors"], 1);
}

#[test]
fn record_failures_keeps_a_recording_of_each_failed_case() {
    let d = tmpdir("sweep-failures");
    // Eq. 22 with a tiny gain cannot converge in 60 iterations; λ = 1 from
    // 5° can.
    let text = r#"
[sweep]
name = "t-fail"
base = "robot-vel22-discrete"
set = { "control.iterations" = 60, "robot_loop.offset_deg" = [4.0, 3.0] }
[[grid]]
field = "law.lambda"
values = [0.01, 1.0]
"#;
    let f = write(&d, "s.toml", text);
    let out = d.join("out");
    let stdout = ok(&dynservo(
        &[
            "sweep",
            &f,
            "--out",
            out.to_str().unwrap(),
            "--record-failures",
            "--quiet",
        ],
        &d,
    ));
    let rows = rows(&out.join("results.parquet"));
    let failed: Vec<u64> = rows
        .iter()
        .filter(|r| !r.converged)
        .map(|r| r.case_id)
        .collect();
    assert_eq!(failed, vec![0], "{rows:?}");
    let rec: Vec<String> = std::fs::read_dir(out.join("failures"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(rec, vec!["case000000.rrd".to_string()], "{stdout}");
    // The recording is of that run: its final angle is the row's.
    let ins = ok(&dynservo(
        &[
            "inspect",
            out.join("failures/case000000.rrd").to_str().unwrap(),
        ],
        &d,
    ));
    let fin = rows[0].final_angle_deg.unwrap();
    assert!(
        ins.contains(&format!("final angle: {fin:.4}°")),
        "{fin} not in {ins}"
    );
}

#[test]
fn validate_and_list_know_the_builtin_sweeps() {
    let d = tmpdir("sweep-list");
    let out = ok(&dynservo(&["sweep", "--list"], &d));
    for n in ["basin-robot", "stability-vel20", "noise-robot"] {
        assert!(out.contains(n), "{out}");
        let v = ok(&dynservo(&["validate", n], &d));
        assert!(v.contains("ok"), "{v}");
    }
    let v = ok(&dynservo(&["validate", "basin-robot"], &d));
    assert!(v.contains("800 cases"), "{v}");
}

/// The built-in `stability-vel20` (kinematic, 256 cases) finds the
/// boundary docs/scenarios.md derives: converged where λτc < 1, not where
/// λτc > 1, away from the boundary itself.
#[test]
fn stability_sweep_finds_the_lambda_tau_c_boundary() {
    let d = tmpdir("sweep-stability");
    let out = d.join("out");
    ok(&dynservo(
        &[
            "sweep",
            "stability-vel20",
            "--out",
            out.to_str().unwrap(),
            "--quiet",
        ],
        &d,
    ));
    let rows = rows(&out.join("results.parquet"));
    assert_eq!(rows.len(), 256);
    let (mut below, mut above) = (0, 0);
    for r in &rows {
        let lambda = r.values[0].as_f64().unwrap();
        let tau = r.tau_c_s.unwrap();
        let lt = lambda * tau;
        if lt < 0.95 {
            assert!(r.converged, "λτc = {lt:.2}: {r:?}");
            below += 1;
        } else if lt > 1.05 {
            assert!(!r.converged, "λτc = {lt:.2}: {r:?}");
            above += 1;
        }
    }
    assert!(below > 60 && above > 60, "{below} below, {above} above");
}

/// Repeats change the scene seed, so each needs its own build: a worker
/// runs the cases of one repeat together (3 builds for 3 repeats on one
/// job), and the rows do not depend on the number of jobs.
#[test]
fn repeats_share_builds_and_rows_do_not_depend_on_jobs() {
    let d = tmpdir("sweep-repeats");
    let text = r#"
[sweep]
name = "t-repeats"
base = "robot-vel22-discrete"
repeats = 3
set = { "control.iterations" = 5 }
[[grid]]
field = "scene.noise_sigma"
values = [0.0, 3.0]
"#;
    let f = write(&d, "s.toml", text);
    let (one, two) = (d.join("one"), d.join("two"));
    let out = ok(&dynservo(
        &[
            "sweep",
            &f,
            "--out",
            one.to_str().unwrap(),
            "--jobs",
            "1",
            "--quiet",
        ],
        &d,
    ));
    assert!(out.contains("3 builds, 3 reuses"), "{out}");
    ok(&dynservo(
        &[
            "sweep",
            &f,
            "--out",
            two.to_str().unwrap(),
            "--jobs",
            "2",
            "--quiet",
        ],
        &d,
    ));
    let a = rows(&one.join("results.parquet"));
    assert_eq!(a, rows(&two.join("results.parquet")));
    let seeds: Vec<i64> = a
        .iter()
        .map(|r| match r.values.last() {
            Some(dynservo::study::value::Cell::Int(s)) => *s,
            v => panic!("{v:?}"),
        })
        .collect();
    assert_eq!(seeds, vec![1, 2, 3, 1, 2, 3]);
    // Noise changes the numbers.
    assert_ne!(a[0].final_angle_deg, a[3].final_angle_deg);
}

/// The cluster recipes of docs/STUDIES.md (Slurm job array, Kubernetes
/// Indexed Job, HyperQueue task array): their own per-task commands, run by
/// docs/studies/simulate.sh with the variables each engine sets (3 tasks,
/// one retried), then their merge, equal the unsharded run.
#[test]
fn cluster_recipes_merge_to_the_unsharded_rows() {
    let d = tmpdir("sweep-recipes");
    let f = write(&d, "s.toml", ROBOT);
    let whole = d.join("whole");
    ok(&dynservo(
        &["sweep", &f, "--out", whole.to_str().unwrap(), "--quiet"],
        &d,
    ));
    let reference = rows(&whole.join("results.parquet"));
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/docs/studies/simulate.sh");
    for engine in ["slurm", "k8s", "hq"] {
        let out = d.join(engine);
        let o = Command::new("bash")
            .args([script, engine, &f, "3", out.to_str().unwrap()])
            .env("DYNSERVO", env!("CARGO_BIN_EXE_dynservo"))
            .current_dir(&d)
            .output()
            .unwrap();
        ok(&o);
        assert_eq!(rows(&out.join("results.parquet")), reference, "{engine}");
        for k in 1..=3 {
            assert!(
                out.join(format!("results-{k}-of-3.parquet")).is_file(),
                "{engine} {k}"
            );
        }
    }
    // A merge with a shard missing names it.
    let partial = d.join("partial");
    for k in [1, 3] {
        ok(&dynservo(
            &[
                "sweep",
                &f,
                "--shard",
                &format!("{k}/3"),
                "--out",
                partial.to_str().unwrap(),
                "--quiet",
            ],
            &d,
        ));
    }
    let m = dynservo(&["sweep", "merge", partial.to_str().unwrap()], &d);
    assert_eq!(m.status.code(), Some(1));
    let err = String::from_utf8_lossy(&m.stderr);
    assert!(
        err.contains("4 case(s) missing (case_id 1, 4, 7, 10)"),
        "{err}"
    );
    assert!(err.contains("shard 2/3"), "{err}");
}

/// The sweep file shown in docs/STUDIES.md is a valid sweep file.
#[test]
fn the_documented_sweep_file_validates() {
    let d = tmpdir("sweep-doc");
    let doc =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/docs/STUDIES.md")).unwrap();
    let block = doc
        .split("```toml\n")
        .nth(1)
        .and_then(|b| b.split("```").next())
        .expect("a toml block in docs/STUDIES.md");
    let f = write(&d, "doc.toml", block);
    let out = ok(&dynservo(&["validate", &f], &d));
    assert!(out.contains("ok (basin-robot:"), "{out}");
}
