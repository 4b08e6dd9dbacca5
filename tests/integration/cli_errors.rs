//! The command line: success paths and every bad-input case (exit status 2,
//! one clear message naming file, line and column, no backtrace).

use crate::common::{dynservo, run_builtin, tmpdir};
use std::path::Path;

const GOOD: &str = r#"[scenario]
name = "t"
[law]
name = "vel22"
lambda = 0.1
[kinematic]
t0 = [2.0, 8.0, 2.0]
"#;

/// Writes `text` to `dir/name` and runs `dynservo validate` and `run` on it;
/// both must fail with status 2 and a message containing `expect`.
fn assert_bad(dir: &Path, name: &str, text: &str, expect: &[&str]) {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    for cmd in ["validate", "run"] {
        let out = dynservo(&[cmd, p.to_str().unwrap()], dir);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{cmd} {name}: {err}");
        assert_eq!(err.lines().count(), 1, "one line expected: {err}");
        assert!(
            !err.contains("panicked") && !err.contains("backtrace"),
            "{err}"
        );
        for e in expect {
            assert!(err.contains(e), "{cmd} {name}: expected {e:?} in {err:?}");
        }
    }
}

fn with(line_from: &str, line_to: &str) -> String {
    assert!(GOOD.contains(line_from));
    GOOD.replace(line_from, line_to)
}

#[test]
fn bad_scenarios_name_file_line_column_and_field() {
    let d = tmpdir("bad");
    assert_bad(
        &d,
        "law.toml",
        &with("name = \"vel22\"", "name = \"vel23\""),
        &["law.toml:4:8", "vel23"],
    );
    assert_bad(
        &d,
        "unknown.toml",
        &with("lambda = 0.1", "lambda = 0.1\ngain = 2"),
        &["unknown.toml:6:1", "gain"],
    );
    assert_bad(
        &d,
        "lambda.toml",
        &with("lambda = 0.1", "lambda = 0.0"),
        &["lambda.toml:5:10", "law.lambda"],
    );
    assert_bad(
        &d,
        "neg.toml",
        &with("lambda = 0.1", "lambda = -2"),
        &["neg.toml:5:10", "law.lambda"],
    );
    assert_bad(
        &d,
        "nan.toml",
        &with("lambda = 0.1", "lambda = nan"),
        &["nan.toml:5:10", "finite"],
    );
    assert_bad(
        &d,
        "inf.toml",
        &with("[2.0, 8.0, 2.0]", "[2.0, inf, 2.0]"),
        &["inf.toml:7:12", "kinematic.t0[1]"],
    );
    assert_bad(
        &d,
        "zero_t.toml",
        &with("[2.0, 8.0, 2.0]", "[0.0, 0.0, 0.0]"),
        &["zero_t.toml:7:6", "kinematic.t0", "zero"],
    );
    let it0 = format!("{GOOD}[control]\niterations = 0\n");
    assert_bad(
        &d,
        "it0.toml",
        &it0,
        &["it0.toml:9:14", "control.iterations"],
    );
    let itbig = format!("{GOOD}[control]\niterations = 1000000000\n");
    assert_bad(
        &d,
        "itbig.toml",
        &itbig,
        &["itbig.toml:9:14", "control.iterations"],
    );
    // 10⁵ iterations × 10⁵ sub-steps: each bound alone, not their product.
    let substeps = format!(
        "{}[control]\niterations = 100000\n",
        with(
            "t0 = [2.0, 8.0, 2.0]",
            "t0 = [2.0, 8.0, 2.0]\nsubsteps = 100000"
        )
    );
    assert_bad(
        &d,
        "substeps.toml",
        &substeps,
        &[
            "substeps.toml:8:12",
            "kinematic.substeps",
            "1.00e10 sub-steps",
        ],
    );
    let itneg = format!("{GOOD}[control]\niterations = -3\n");
    assert_bad(&d, "itneg.toml", &itneg, &["itneg.toml:9:14"]);
    for (f, v) in [
        ("fov0.toml", "0.0"),
        ("fov180.toml", "180.0"),
        ("fovneg.toml", "-5.0"),
    ] {
        let t = format!("{GOOD}[camera]\nfov_deg = {v}\n");
        assert_bad(&d, f, &t, &[&format!("{f}:9:11"), "camera.fov_deg"]);
    }
    assert_bad(
        &d,
        "syntax.toml",
        "[scenario\nname = 1\n",
        &["syntax.toml:1:"],
    );
    assert_bad(
        &d,
        "missing_law.toml",
        "[scenario]\nname = \"t\"\n",
        &["missing_law.toml", "law"],
    );
}

#[test]
fn missing_file_and_unknown_name() {
    let d = tmpdir("missing");
    for cmd in ["run", "validate", "show"] {
        let out = dynservo(&[cmd, "no/such/file.toml"], &d);
        assert_eq!(out.status.code(), Some(2));
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            err.contains("no/such/file.toml") && err.contains("cannot read"),
            "{err}"
        );
    }
    let out = dynservo(&["run", "paper-fig77"], &d);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("built-in"));
}

#[test]
fn unwritable_outputs_are_input_errors() {
    let d = tmpdir("unwritable");
    std::fs::write(d.join("afile"), "x").unwrap();
    let bad = d.join("afile/sub/out.rrd");
    for flag in ["--out", "--csv", "--json"] {
        let out = dynservo(
            &["run", "paper-fig10-vel22", flag, bad.to_str().unwrap()],
            &d,
        );
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{flag}: {err}");
        assert!(err.contains("afile/sub"), "{err}");
    }
}

/// Every subcommand that writes files refuses an output it cannot write
/// with exit status 2 and a message naming the path, as `run` does, before
/// doing the work: a folder under a regular file, and (Linux) a folder of
/// a file system nobody may write, even root.
#[test]
fn unwritable_outputs_are_input_errors_for_every_subcommand() {
    let d = tmpdir("unwritable-all");
    std::fs::write(d.join("afile"), "x").unwrap();
    let ok = dynservo(
        &["run", "paper-fig7-foe", "--csv", "s.csv", "--out", "s.rrd"],
        &d,
    );
    assert!(
        ok.status.success(),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );
    let mut targets = vec![d.join("afile/sub/x.png").display().to_string()];
    if cfg!(target_os = "linux") {
        targets.push("/proc/dynservo-no-such-dir/x.png".into());
        targets.push("/proc/x.png".into());
    }
    for bad in &targets {
        let bad = bad.as_str();
        let cases: Vec<Vec<&str>> = vec![
            vec!["plot", "s.csv", "--out", bad],
            vec!["plot", "s.rrd", "--out", bad],
            vec!["run", "paper-fig7-foe", "--csv", bad],
            vec!["run", "paper-fig7-foe", "--json", bad],
            vec!["run", "paper-fig7-foe", "--out", bad],
            vec!["render", "scene-floor", "--out", bad],
            vec!["photos", "--out", bad],
        ];
        for args in cases {
            let out = dynservo(&args, &d);
            let err = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
            assert_eq!(err.lines().count(), 1, "{args:?}: {err}");
            let dir = Path::new(bad).parent().unwrap().display().to_string();
            assert!(err.contains(&dir), "{args:?}: expected {dir:?} in {err}");
            assert!(err.contains("cannot write"), "{args:?}: {err}");
        }
    }
    // Nothing was created: no folder, no output, no probe file.
    let mut left: Vec<String> = std::fs::read_dir(&d)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    left.sort();
    assert_eq!(left, ["afile", "s.csv", "s.rrd"]);
    // `render --frame` past the run's last iteration is refused before any tick.
    let out = dynservo(
        &[
            "render",
            "scene-floor",
            "--out",
            "f.png",
            "--frame",
            "4000000000",
        ],
        &d,
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("--frame") && err.contains("control.iterations"),
        "{err}"
    );
    assert!(!d.join("f.png").exists());
    // `sweep --jobs` beyond the bound.
    let out = dynservo(
        &[
            "sweep",
            "stability-vel20",
            "--jobs",
            "100000",
            "--out",
            "sw",
        ],
        &d,
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("--jobs") && err.contains("1024"), "{err}");
}

#[test]
fn run_by_name_from_any_directory() {
    let d = tmpdir("anydir");
    let out = dynservo(
        &[
            "run",
            "paper-fig7-foe",
            "--json",
            "s.json",
            "--csv",
            "s.csv",
        ],
        &d,
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    let last = stdout.lines().last().unwrap();
    assert!(
        last.contains("final angle") && last.contains("paper-fig7-foe"),
        "{last}"
    );
    assert!(d.join("recordings/paper-fig7-foe.rrd").exists());
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("s.json")).unwrap()).unwrap();
    for key in [
        "scenario",
        "law",
        "iterations",
        "final_angle_deg",
        "converged",
        "status",
    ] {
        assert!(json.get(key).is_some(), "missing {key} in {json}");
    }
    assert_eq!(json["converged"], serde_json::Value::Bool(true));
    let header = std::fs::read_to_string(d.join("s.csv")).unwrap();
    assert!(header.starts_with("iteration,sim_time,U,V,W,A,B,task_error,angle_deg"));
    // inspect reads the recording back
    let out = dynservo(&["inspect", "recordings/paper-fig7-foe.rrd"], &d);
    let s = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success() && s.contains("iterations: 100") && s.contains("plots/angle/deg"),
        "{s}"
    );
}

#[test]
fn list_show_validate_help() {
    let d = tmpdir("list");
    let out = dynservo(&["list"], &d);
    let s = String::from_utf8_lossy(&out.stdout);
    for name in dynservo::scenario::builtin::names() {
        assert!(s.contains(name), "{name} not listed");
    }
    let out = dynservo(&["show", "paper-fig9-vel20"], &d);
    let s = String::from_utf8_lossy(&out.stdout);
    assert!(
        s.contains("substeps = 500") && s.contains("converged_deg"),
        "{s}"
    );
    // `show` output is itself a valid scenario.
    std::fs::write(d.join("shown.toml"), s.as_bytes()).unwrap();
    assert!(dynservo(&["validate", "shown.toml"], &d).status.success());
    for sub in ["list", "run", "validate", "show", "inspect"] {
        let out = dynservo(&[sub, "--help"], &d);
        assert!(out.status.success(), "{sub} --help");
    }
    let out = dynservo(&["inspect", "shown.toml"], &d);
    assert_eq!(out.status.code(), Some(2));
}

/// Every field `dynservo show` prints is documented in docs/scenarios.md
/// under its section's heading.
#[test]
fn scenario_docs_cover_every_field() {
    let d = tmpdir("docs");
    std::fs::write(
        d.join("all.toml"),
        "[scenario]\nname = \"all\"\nworld = \"robot\"\n[law]\nname = \"vel22\"\nlambda = 1.0\n[detection]\n",
    )
    .unwrap();
    let out = dynservo(&["show", "all.toml"], &d);
    assert!(out.status.success());
    let shown: toml::Table = toml::from_str(&String::from_utf8_lossy(&out.stdout)).unwrap();
    let docs =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/docs/scenarios.md")).unwrap();
    fn walk(prefix: &str, t: &toml::Table, docs: &str, missing: &mut Vec<String>) {
        let heading = format!("`[{prefix}]`\n");
        let section = docs
            .split(&heading)
            .nth(1)
            .map(|s| s.split("\n#").next().unwrap_or(""));
        for (k, v) in t {
            let path = if prefix.is_empty() {
                k.clone()
            } else {
                format!("{prefix}.{k}")
            };
            match v {
                toml::Value::Table(sub) => walk(&path, sub, docs, missing),
                _ => {
                    if !section.is_some_and(|s| s.contains(&format!("| `{k}` |"))) {
                        missing.push(path);
                    }
                }
            }
        }
    }
    let mut missing = Vec::new();
    for (k, v) in &shown {
        if let toml::Value::Table(t) = v {
            walk(k, t, &docs, &mut missing);
        }
    }
    assert!(missing.is_empty(), "undocumented fields: {missing:?}");
}

/// `dynservo bench --quick` prints a row for every group of cases.
#[test]
fn bench_table_has_every_group() {
    let d = tmpdir("bench");
    let out = dynservo(&["bench", "--quick"], &d);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s = String::from_utf8_lossy(&out.stdout);
    for g in [
        "| motion |",
        "| filter |",
        "| render |",
        "| detect |",
        "| robot |",
        "| scenario |",
    ] {
        assert!(s.contains(g), "no {g} row in\n{s}");
    }
    assert!(s.contains("320×240") && s.contains("640×480"), "{s}");
}

/// Runs `dynservo estimate` in `dir` and returns (status, stdout, stderr).
fn estimate(dir: &Path, args: &[&str]) -> (Option<i32>, String, String) {
    let mut all = vec!["estimate"];
    all.extend_from_slice(args);
    let out = dynservo(&all, dir);
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Every bad input of `estimate` exits 2 with one line naming the file or
/// flag; a numerical outcome on valid frames is a status with exit 0.
#[test]
fn estimate_bad_input_exits_2_naming_the_file() {
    use dynservo::image::GrayImage;
    use dynservo::motion::io::write_png_gray;
    let d = tmpdir("estimate-bad");
    let textured = |w: usize, h: usize| {
        let mut img = GrayImage::new(w, h);
        for (k, v) in img.data.iter_mut().enumerate() {
            *v = ((k * 37) % 251) as f32;
        }
        img
    };
    write_png_gray(&d.join("one.png"), &GrayImage::new(1, 1)).unwrap();
    write_png_gray(&d.join("a.png"), &textured(32, 24)).unwrap();
    write_png_gray(&d.join("b.png"), &textured(32, 24)).unwrap();
    write_png_gray(&d.join("c.png"), &textured(24, 32)).unwrap();
    write_png_gray(&d.join("flat0.png"), &GrayImage::new(32, 24)).unwrap();
    write_png_gray(&d.join("flat1.png"), &GrayImage::new(32, 24)).unwrap();
    std::fs::write(d.join("text.png"), b"not an image").unwrap();
    std::fs::write(d.join("cut.pgm"), b"P5\n32 24\n255\n\x01\x02").unwrap();
    let cases: &[(&[&str], &[&str])] = &[
        (
            &["one.png", "one.png"],
            &["one.png", "1×1", "too small", "5×5"],
        ),
        (&["a.png", "one.png"], &["one.png", "too small"]),
        (&["a.png", "c.png"], &["c.png", "a.png", "24×32", "32×24"]),
        (&["a.png", "missing.png"], &["missing.png", "cannot read"]),
        (
            &["text.png", "a.png"],
            &["text.png", "unsupported image format"],
        ),
        (&["a.png", "cut.pgm"], &["cut.pgm", "truncated"]),
        (&["a.png", "b.png", "--fov", "0"], &["--fov"]),
        (&["a.png", "b.png", "--fov", "nan"], &["--fov"]),
        (
            &[
                "a.png", "b.png", "--fx", "0", "--fy", "10", "--cx", "1", "--cy", "1",
            ],
            &["--fx"],
        ),
        (
            &[
                "a.png", "b.png", "--fx", "10", "--fy", "10", "--cx", "inf", "--cy", "1",
            ],
            &["--fx/--fy/--cx/--cy"],
        ),
    ];
    for (args, expect) in cases {
        let (code, stdout, err) = estimate(&d, args);
        assert_eq!(code, Some(2), "{args:?}: {err}");
        assert!(stdout.is_empty(), "{args:?}: {stdout}");
        assert_eq!(err.lines().count(), 1, "{args:?}: one line expected: {err}");
        for e in *expect {
            assert!(err.contains(e), "{args:?}: expected {e:?} in {err:?}");
        }
    }
    // An unknown method is refused by the argument parser, which lists the choices.
    let (code, _, err) = estimate(&d, &["a.png", "b.png", "--method", "magic"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("magic")
            && err.contains("foe")
            && err.contains("affine")
            && err.contains("robust"),
        "{err}"
    );
    // Valid frames without texture: a numerical outcome, exit 0.
    for m in ["foe", "affine", "robust"] {
        let (code, stdout, err) =
            estimate(&d, &["flat0.png", "flat1.png", "--json", "--method", m]);
        assert_eq!(code, Some(0), "{m}: {err}");
        let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
        assert_eq!(v["status"], "no_texture", "{m}: {v}");
        assert_eq!(v["method"], m, "{v}");
    }
    // The help text says which is which.
    let out = dynservo(&["estimate", "--help"], &d);
    let help = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success());
    assert!(
        help.contains("Exit status 2")
            && help.contains("no_texture")
            && help.contains("status is 0"),
        "{help}"
    );
    assert!(
        help.contains("[possible values: foe, affine, robust]") || help.contains("Possible values"),
        "{help}"
    );
}

/// `inspect` on an empty file, a file that is not a recording, a missing
/// file and a truncated recording: exit 2 with a message saying which.
#[test]
fn inspect_bad_files_exit_2_saying_which() {
    let d = tmpdir("inspect-bad");
    std::fs::write(d.join("empty.rrd"), b"").unwrap();
    std::fs::write(d.join("notes.rrd"), b"these are not rerun bytes").unwrap();
    let cases: &[(&str, &[&str])] = &[
        ("empty.rrd", &["empty.rrd", "empty file"]),
        ("notes.rrd", &["notes.rrd", "not a Rerun recording"]),
        ("missing.rrd", &["missing.rrd", "cannot read recording"]),
    ];
    for (file, expect) in cases {
        let out = dynservo(&["inspect", file], &d);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{file}: {err}");
        assert!(out.stdout.is_empty(), "{file}");
        assert_eq!(err.lines().count(), 1, "{file}: {err}");
        for e in *expect {
            assert!(err.contains(e), "{file}: expected {e:?} in {err:?}");
        }
    }
    // A real recording, then its first 60%.
    run_builtin("paper-fig7-foe", &d);
    let bytes = std::fs::read(d.join("paper-fig7-foe.rrd")).unwrap();
    let full = dynservo(&["inspect", "paper-fig7-foe.rrd"], &d);
    assert!(full.status.success());
    std::fs::write(d.join("cut.rrd"), &bytes[..bytes.len() * 6 / 10]).unwrap();
    let out = dynservo(&["inspect", "cut.rrd"], &d);
    let err = String::from_utf8_lossy(&out.stderr);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.contains("cut.rrd") && err.contains("truncated recording"),
        "{err}"
    );
    let partial = dynservo::record::inspect::read(&d.join("cut.rrd"))
        .unwrap_err()
        .partial()
        .cloned()
        .unwrap();
    assert!(partial.messages > 0 && !partial.entities.is_empty());
    for counted in [
        format!("read {} messages", partial.messages),
        format!("{} entities", partial.entities.len()),
        format!("{} iterations", partial.iterations),
    ] {
        assert!(err.contains(&counted), "expected {counted:?} in {err}");
    }
    // What could be read is printed, as for a whole recording.
    assert!(
        stdout.contains(&format!("iterations: {}", partial.iterations))
            && stdout.contains(&format!("entities ({})", partial.entities.len())),
        "{stdout}"
    );
}

/// `render` with a URDF whose visual mesh is missing: it still renders, and
/// warns naming the link and the mesh.
#[test]
fn render_warns_about_a_missing_visual_mesh() {
    let d = tmpdir("render-mesh");
    let urdf = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/assets/afma6.urdf"))
        .unwrap()
        .replace(
            "</robot>",
            "  <link name=\"lamp\"><visual><geometry><mesh filename=\"meshes/lamp.stl\"/></geometry></visual></link>\n  <joint name=\"lamp_mount\" type=\"fixed\"><parent link=\"camera_housing\"/><child link=\"lamp\"/></joint>\n</robot>",
        );
    std::fs::write(d.join("arm.urdf"), urdf).unwrap();
    let scenario = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenarios/scene-floor.toml"
    ))
    .unwrap();
    let scenario = if scenario.contains("[robot]\n") {
        scenario.replace("[robot]\n", "[robot]\nurdf = \"arm.urdf\"\n")
    } else {
        format!("{scenario}\n[robot]\nurdf = \"arm.urdf\"\n")
    };
    std::fs::write(d.join("s.toml"), scenario).unwrap();
    let out = dynservo(&["render", "s.toml", "--out", "f.png"], &d);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("warning: link `lamp`: visual mesh `meshes/lamp.stl` not found")
            && err.contains("the link has no visual"),
        "{err}"
    );
    assert!(d.join("f.png").exists());
}
