//! `dynservo plot`: every figure from a recording and from a CSV table,
//! decoded and checked for its curves; bad input refused with status 2.

use crate::common::{dynservo, run_builtin, tmpdir};
use dynservo::plot::{Figure, RunTable};
use std::path::Path;

/// Decodes an RGB PNG: (width, height, pixels).
fn decode(path: &Path) -> (u32, u32, Vec<[u8; 3]>) {
    let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut r = dec.read_info().unwrap();
    let mut buf = vec![0; r.output_buffer_size().unwrap()];
    let info = r.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb);
    let px = buf[..info.buffer_size()]
        .chunks(3)
        .map(|p| [p[0], p[1], p[2]])
        .collect();
    (info.width, info.height, px)
}

/// Pixels within 40 of `c` on every channel.
fn count(px: &[[u8; 3]], c: [u8; 3]) -> usize {
    px.iter()
        .filter(|p| (0..3).all(|i| (p[i] as i32 - c[i] as i32).abs() < 40))
        .count()
}

#[test]
fn every_figure_is_drawn_from_the_recording_and_the_report_one_from_csv() {
    let d = tmpdir("fig-all");
    run_builtin("robot-detect-moving-box", &d);
    run_builtin("paper-fig10-vel22", &d);
    let cases = [
        ("robot-detect-moving-box.rrd", "report", 4),
        ("robot-detect-moving-box.rrd", "affine", 4),
        ("robot-detect-moving-box.rrd", "joints", 2),
        ("robot-detect-moving-box.rrd", "detection", 2),
        ("paper-fig10-vel22.rrd", "report", 4),
        ("paper-fig10-vel22.csv", "report", 4),
        ("paper-fig10-vel22.csv", "affine", 4),
    ];
    for (input, what, panels) in cases {
        let out = d.join(format!("{input}-{what}.png"));
        let o = dynservo(
            &[
                "plot",
                d.join(input).to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
                "--what",
                what,
            ],
            &d,
        );
        let stdout = String::from_utf8_lossy(&o.stdout);
        assert!(o.status.success(), "{input} {what}: {o:?}");
        assert!(stdout.contains(&format!("{panels} panels")), "{stdout}");
        let (w, h, px) = decode(&out);
        assert_eq!((w, h), (1600, 1100));
        // The series colours are drawn as curves (U/a1/q0/false positives
        // red, V/a4/q1 blue, IoU green) and text in black.
        let colours: &[[u8; 3]] = match what {
            "detection" => &[[228, 26, 28], [77, 175, 74], [0, 0, 0]],
            _ => &[[228, 26, 28], [55, 126, 184], [0, 0, 0]],
        };
        for &c in colours {
            assert!(
                count(&px, c) > 400,
                "{input} {what}: {c:?} {}",
                count(&px, c)
            );
        }
        if what == "report" {
            // The task function (purple) and the angle (orange) panels.
            for c in [[152, 78, 163], [255, 127, 0]] {
                assert!(count(&px, c) > 400, "{input}: {c:?} {}", count(&px, c));
            }
        }
    }
    // The same figure from the CSV and from the recording: same series.
    let a = RunTable::read(&d.join("paper-fig10-vel22.csv")).unwrap();
    let b = RunTable::read(&d.join("paper-fig10-vel22.rrd")).unwrap();
    for col in ["U", "V", "W", "A", "B", "task_error", "a1", "tau_c"] {
        let (x, y) = (a.column(col).unwrap(), b.column(col).unwrap());
        assert_eq!(x.len(), y.len(), "{col}");
        for (p, q) in x.iter().zip(y) {
            assert!(
                p.0 == q.0 && (p.1 - q.1).abs() <= 1e-12 * p.1.abs().max(1.0),
                "{col}"
            );
        }
    }
    // The recording keeps sim_time in whole nanoseconds.
    assert_eq!(a.sim_time.len(), b.sim_time.len());
    for ((k, t), (k2, t2)) in a.sim_time.iter().zip(&b.sim_time) {
        assert!(k == k2 && (t - t2).abs() < 1e-9, "{k}: {t} vs {t2}");
    }
    assert!(a.time_is_iterations());
    let robot = RunTable::read(&d.join("robot-detect-moving-box.rrd")).unwrap();
    assert!(!robot.time_is_iterations());
    assert_eq!(robot.joints().len(), 6);
    let panels = Figure::Report.panels(&robot).unwrap();
    assert_eq!(panels[0].x_label, "time (s)");
    assert_eq!(panels[0].y_label, "m/s");
}

#[test]
fn bad_plot_input_is_refused_with_status_2_naming_the_file() {
    let d = tmpdir("fig-bad");
    run_builtin("paper-fig7-foe", &d);
    std::fs::write(d.join("empty.csv"), "").unwrap();
    std::fs::write(d.join("other.csv"), "a,b\n1,2\n").unwrap();
    std::fs::write(d.join("bytes.bin"), [0xffu8, 0xfe, 0x00, 0x81]).unwrap();
    let rrd = std::fs::read(d.join("paper-fig7-foe.rrd")).unwrap();
    std::fs::write(d.join("cut.rrd"), &rrd[..rrd.len() / 2]).unwrap();
    let cases: [(&str, &str, &str); 6] = [
        ("missing.rrd", "report", "missing.rrd"),
        ("empty.csv", "report", "empty CSV"),
        ("other.csv", "report", "not a dynservo run table"),
        ("bytes.bin", "report", "neither a Rerun recording"),
        ("cut.rrd", "report", "truncated"),
        ("paper-fig7-foe.csv", "joints", "only in the .rrd"),
    ];
    for (input, what, expect) in cases {
        let out = d.join("x.png");
        let o = dynservo(
            &[
                "plot",
                input,
                "--out",
                out.to_str().unwrap(),
                "--what",
                what,
            ],
            &d,
        );
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{input}: {err}");
        assert!(
            err.contains(input) && err.contains(expect),
            "{input}: {err}"
        );
        assert!(!out.exists(), "{input}: a figure was written");
    }
}
