//! Helpers shared by the integration tests.

use dynservo::run::{run_scenario, RunOptions, Summary};
use dynservo::scenario;
use std::path::PathBuf;
use std::process::{Command, Output};

/// A fresh temporary directory for one test.
pub fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dynservo-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Runs a built-in scenario through the library, writing into `dir`.
pub fn run_builtin(name: &str, dir: &std::path::Path) -> Summary {
    let loaded = scenario::load(name).unwrap();
    let opts = RunOptions {
        out: Some(dir.join(format!("{name}.rrd"))),
        csv: Some(dir.join(format!("{name}.csv"))),
        json: Some(dir.join(format!("{name}.json"))),
        spawn: false,
        no_recording: false,
    };
    run_scenario(&loaded, &opts, |_| {}).unwrap()
}

/// The numbers of a JSON array (panics on anything else: a test helper).
pub fn f64s(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .unwrap_or_else(|| panic!("not an array: {v}"))
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

/// Runs the `dynservo` binary.
pub fn dynservo(args: &[&str], cwd: &std::path::Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_dynservo"))
        .args(args)
        .current_dir(cwd)
        .output()
        .unwrap()
}

/// Reads a CSV written by `run --csv` into (header, rows).
pub fn read_csv(path: &std::path::Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    (header, rows)
}

/// One numeric column of a CSV.
pub fn column(path: &std::path::Path, name: &str) -> Vec<f64> {
    let (h, rows) = read_csv(path);
    let i = h
        .iter()
        .position(|c| c == name)
        .unwrap_or_else(|| panic!("no column {name}"));
    rows.iter().map(|r| r[i].parse().unwrap()).collect()
}
