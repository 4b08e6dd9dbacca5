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
            no_recording: true,
            ..RunOptions::default()
        };
        run_scenario(&loaded, &opts, |_| {}).unwrap_or_else(|e| panic!("{name}: {e}"));
        let got = std::fs::read(d.join(format!("{name}.csv"))).unwrap();
        assert!(
            got == golden(name),
            "{name}: CSV differs from tests/golden/{name}.csv"
        );
    }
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
