//! Every built-in scenario gives the CSV it gave before the redesign of the
//! control loop (tests/golden/NAME.csv, written by the binary of commit
//! b764ede), byte for byte, with the SIMD kernels and with
//! `DYNSERVO_SIMD=portable`; and the same JSON summary, value for value
//! (tests/golden/NAME.json, the same run's `--json` less its recording path).
//! `robot-accel`, `robot-detect-moving-box` and `robot-vel20-continuous`
//! were rewritten when the renderer kept the extrapolated shade of edge
//! pixels a gray level (issue 14's property tests found shades far out of
//! range; a few pixels of these runs had one). Every robot scenario's was
//! rewritten in issue 11 (the arm re-solves its joint velocities at every
//! physics sub-step, and the AFMA6 law scenarios got a start with room for
//! random starts; see robot.rs's pins); the kinematic ones did not change.
//! The four detection scenarios' JSON gained `detection.tracks` and each
//! region's `divergence_std` in issue 13, part 2 (tracked regions); their
//! CSV did not change.
//!
//! `robot-panda-vel22-discrete` and `robot-iiwa-foe` were rewritten when
//! articulated arms got their armature (`[robot] armature_ratio`, derived
//! from the joint-space mass matrix): final angles 0.214° → 0.237° and
//! 0.331° → 0.308°.
//!
//! `DYNSERVO_BLESS=NAME[,NAME…] cargo test --test integration every_builtin`
//! rewrites both goldens of the built-ins it names, and only those: a
//! golden is rewritten by name, never all at once, so that a change cannot
//! bless a scenario it was not meant to move (the others still fail).

use crate::common::tmpdir;
use dynservo::run::{run_scenario, RunOptions};
use std::path::Path;

fn golden(name: &str) -> Vec<u8> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/golden")
        .join(format!("{name}.csv"));
    std::fs::read(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn every_builtin_gives_its_golden_csv() {
    let d = tmpdir("golden-lib");
    let names = dynservo::scenario::builtin::names();
    assert_eq!(names.len(), 22, "a new built-in needs its golden CSV");
    for name in names {
        let loaded = dynservo::scenario::load(name).unwrap();
        let opts = RunOptions {
            csv: Some(d.join(format!("{name}.csv"))),
            json: Some(d.join(format!("{name}.json"))),
            no_recording: true,
            ..RunOptions::default()
        };
        run_scenario(&loaded, &opts, |_| {}).unwrap_or_else(|e| panic!("{name}: {e}"));
        let got = std::fs::read(d.join(format!("{name}.csv"))).unwrap();
        let summary = summary_value(&d.join(format!("{name}.json")));
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden");
        if blessed(name) {
            // Only the goldens that differ are rewritten (the others keep
            // their formatting).
            if got != golden(name) {
                std::fs::write(dir.join(format!("{name}.csv")), &got).unwrap();
            }
            if summary == summary_value(&dir.join(format!("{name}.json"))) {
                continue;
            }
            std::fs::copy(
                d.join(format!("{name}.json")),
                dir.join(format!("{name}.json")),
            )
            .unwrap();
            continue;
        }
        assert!(
            got == golden(name),
            "{name}: CSV differs from tests/golden/{name}.csv"
        );
        assert!(
            summary == summary_value(&dir.join(format!("{name}.json"))),
            "{name}: JSON summary differs from tests/golden/{name}.json"
        );
    }
}

/// Whether `DYNSERVO_BLESS` names this built-in (a comma-separated list of
/// names; no wildcard).
fn blessed(name: &str) -> bool {
    std::env::var("DYNSERVO_BLESS").is_ok_and(|v| v.split(',').any(|n| n.trim() == name))
}

/// A run's JSON summary, less its recording path (absent with no recording).
fn summary_value(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut v: serde_json::Value =
        serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    if let Some(o) = v.as_object_mut() {
        o.remove("recording");
    }
    v
}

#[test]
fn portable_kernels_give_the_golden_csv() {
    let d = tmpdir("golden-portable");
    for name in dynservo::scenario::builtin::names() {
        let csv = d.join(format!("{name}.csv"));
        let rrd = d.join(format!("{name}.rrd"));
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_dynservo"))
            .args(["run", name, "--quiet", "--csv"])
            .arg(&csv)
            .arg("--out")
            .arg(&rrd)
            .env("DYNSERVO_SIMD", "portable")
            .current_dir(&d)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let got = std::fs::read(&csv).unwrap();
        assert!(
            got == golden(name),
            "{name}: CSV with DYNSERVO_SIMD=portable differs from tests/golden/{name}.csv"
        );
    }
}
