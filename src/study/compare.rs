//! The sweep comparison: a Rerun recording (`.rrd`) of the report's curves
//! with one entity per group, so that the groups can be compared, hidden
//! and hovered in one viewer.
//!
//! | entity | what |
//! |--------|------|
//! | `summary` | the sweep, and per group its cases, converged cases and errors (Markdown) |
//! | `success_rate/<group>` | converged cases (%) against the report's x column, on a sequence timeline named after it |
//! | `final_angle_hist/<group>` | final angles, % of the group's cases per 0.25-decade bin of log10(angle in degrees), as a static bar chart (the groups' bars side by side) |
//! | `final_angle_cdf/<group>` | empirical CDF of the final angle (%), on the timeline `final_angle_log10_x100` (100 · log10 of the angle in degrees, −200 … 225) |
//!
//! The success-rate points are those of the PNG report
//! ([`super::figure::draw_report`]: bins for `initial_angle_deg` and for
//! columns with many values). A sequence timeline holds integers, so the x
//! values are scaled by the smallest power of ten that keeps them within
//! 0.5% and distinct, and the scale is in the timeline's name
//! (`law.lambda_x1000`); a log-spaced column is logged as its log10
//! (`law.lambda_log10_x1000`), a text column as the index of its value
//! (`law_index`, the values listed in `summary`). Each group has its colour
//! and marker of the PNG, and its name on every series. The blueprint shows
//! the success rate, the histogram, the CDF and the summary in a 2 × 2
//! grid, the time panel on the success-rate timeline (the CDF view needs
//! `final_angle_log10_x100` chosen in the time panel). Group names are
//! escaped as entity path parts.

use super::figure::{
    final_angles, group_colour, group_stats, success_curves, SuccessCurves, XKind, ANGLE_MAX,
    ANGLE_MIN,
};
use super::row::{ResultsMeta, Row};
use super::value::short_float;
use crate::record::{quiet_blueprint, send_with_properties, Properties};
use rerun::blueprint::components::PlayState;
use rerun::blueprint::{
    BarChartView, Blueprint, ContainerLike, Horizontal, Tabs, TextDocumentView, TimeSeriesView,
    Vertical,
};
use rerun::components::MarkerShape;
use rerun::datatypes::{TimeInt, TimeRange, TimeRangeBoundary};
use rerun::external::re_log_types::TimelineName;
use rerun::external::re_sdk_types::blueprint::archetypes::{ScalarAxis, TimeAxis};
use rerun::AsComponents;
use rerun::{EntityPath, EntityPathPart, RecordingStream};
use std::path::Path;

/// The timeline of the final-angle CDF.
pub(crate) const CDF_TIMELINE: &str = "final_angle_log10_x100";
/// The CDF's keys: 100 · log10 of 0.01° … 180°, every 5.
const CDF_SPAN: (i64, i64) = (-200, 225);
/// Width of a histogram bin, decades.
const HIST_BIN: f64 = 0.25;

/// The entity name of each group: ASCII letters, digits, `-` and `.`
/// kept, every other run of characters one `_` (`robot-foe · discrete` →
/// `robot-foe_discrete`), `group` when nothing is left, and `_2`, `_3` …
/// added when two groups would get the same name. The viewer shows these
/// names escaped otherwise (`\u{00B7}`), and the bar chart's legend has
/// nothing but the entity path.
pub(crate) fn entity_names(groups: &[String]) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for g in groups {
        let mut s = String::new();
        for c in g.chars() {
            if c.is_ascii_alphanumeric() || c == '-' || c == '.' {
                s.push(c);
            } else if !s.ends_with('_') {
                s.push('_');
            }
        }
        let s = s.trim_matches('_').to_string();
        let base = if s.is_empty() { "group".to_string() } else { s };
        let mut name = base.clone();
        let mut k = 2;
        while out.contains(&name) {
            name = format!("{base}_{k}");
            k += 1;
        }
        out.push(name);
    }
    out
}

/// The entity path `<kind>/<name>` (`name` from [`entity_names`], one
/// path part).
pub(crate) fn group_path(kind: &str, name: &str) -> EntityPath {
    EntityPath::from(vec![EntityPathPart::new(kind), EntityPathPart::new(name)])
}

/// The power of ten (1 … 10⁶) that turns `xs` into distinct integers
/// within 0.5% (or 10⁶).
pub(crate) fn timeline_scale(xs: &[f64]) -> i64 {
    for k in 0..6 {
        let s = 10f64.powi(k);
        let scaled: Vec<f64> = xs.iter().map(|x| x * s).collect();
        let close = scaled
            .iter()
            .all(|v| (v - v.round()).abs() <= 0.005 * v.abs().max(1.0));
        let mut r: Vec<i64> = scaled.iter().map(|v| v.round() as i64).collect();
        r.sort_unstable();
        r.dedup();
        if close && r.len() == scaled.len() {
            return s as i64;
        }
    }
    1_000_000
}

/// The success-rate timeline: its name and the integer of each x position.
pub(crate) fn success_timeline(sc: &SuccessCurves) -> (String, Vec<(f64, i64)>) {
    let name = if sc.x_name.is_empty() {
        "x"
    } else {
        &sc.x_name
    };
    if let XKind::Categories(_) = sc.kind {
        let keys = sc.xs.iter().map(|&x| (x, x.round() as i64)).collect();
        return (format!("{name}_index"), keys);
    }
    let log = sc.log_x();
    let vals: Vec<f64> = sc
        .xs
        .iter()
        .map(|&x| if log { x.log10() } else { x })
        .collect();
    // log10 values need absolute, not relative, precision: 0.001 decade
    // (0.23% in x) unless that merges two values.
    let s = if log {
        (3..=6)
            .map(|k| 10i64.pow(k))
            .find(|&s| {
                let mut r: Vec<i64> = vals.iter().map(|v| (v * s as f64).round() as i64).collect();
                r.dedup();
                r.len() == vals.len()
            })
            .unwrap_or(1_000_000)
    } else {
        timeline_scale(&vals)
    };
    let keys = sc
        .xs
        .iter()
        .zip(&vals)
        .map(|(&x, v)| (x, (v * s as f64).round() as i64))
        .collect();
    let tl = match (log, s) {
        (true, _) => format!("{name}_log10_x{s}"),
        (false, 1) => name.to_string(),
        (false, _) => format!("{name}_x{s}"),
    };
    (tl, keys)
}

/// The marker of group `i` (the PNG's shapes: circle, triangle, square,
/// diamond, cross).
fn group_marker(i: usize) -> MarkerShape {
    [
        MarkerShape::Circle,
        MarkerShape::Up,
        MarkerShape::Square,
        MarkerShape::Diamond,
        MarkerShape::Cross,
    ][i % 5]
}

fn summary(meta: &ResultsMeta, rows: &[Row], sc: &SuccessCurves, timeline: &str) -> String {
    let mut md = format!("# {}\n\n", meta.sweep);
    if !meta.description.is_empty() {
        md.push_str(&format!("{}\n\n", meta.description));
    }
    md.push_str(&format!(
        "{} of the sweep's {} cases; success rate against `{}` on the timeline `{timeline}`",
        rows.len(),
        meta.cases,
        sc.x_name
    ));
    match &sc.kind {
        XKind::Bins { width, count, .. } => md.push_str(&format!(
            " ({count} bins of {}, at their centres)",
            short_float(*width)
        )),
        XKind::Categories(c) => {
            let list: Vec<String> = c
                .iter()
                .enumerate()
                .map(|(i, v)| format!("{i} = {v}"))
                .collect();
            md.push_str(&format!(" ({})", list.join(", ")));
        }
        XKind::Distinct { .. } => {}
    }
    md.push_str(".\n\n| group | cases | converged | % | could not run |\n|---|---|---|---|---|\n");
    for g in group_stats(rows) {
        let pct = if g.cases > 0 {
            short_float(100.0 * g.converged as f64 / g.cases as f64)
        } else {
            "–".into()
        };
        md.push_str(&format!(
            "| {} | {} | {} | {pct} | {} |\n",
            g.name.replace('|', "\\|"),
            g.cases,
            g.converged,
            g.errors
        ));
    }
    md
}

/// Logs everything but the blueprint; returns the success-rate timeline
/// and its first and last key.
fn log_all(
    rec: &RecordingStream,
    meta: &ResultsMeta,
    rows: &[Row],
) -> Result<(String, (i64, i64)), String> {
    let e = |e: rerun::RecordingStreamError| e.to_string();
    let sc = success_curves(meta, rows);
    let (timeline, keys) = success_timeline(&sc);
    let success_tl = TimelineName::try_new(&timeline).map_err(|e| e.to_string())?;
    rec.log_static(
        "summary",
        &rerun::TextDocument::from_markdown(summary(meta, rows, &sc, &timeline)),
    )
    .map_err(e)?;
    let key = |x: f64| keys.iter().find(|k| k.0 == x).map(|k| k.1);
    let style = |rec: &RecordingStream, path: &EntityPath, i: usize, name: &str| {
        let c = group_colour(i);
        rec.log_static(
            path.clone(),
            &rerun::SeriesLines::new()
                .with_names([name])
                .with_colors([c])
                .with_widths([2.5]),
        )?;
        rec.log_static(
            path.clone(),
            &rerun::SeriesPoints::new()
                .with_names([name])
                .with_colors([c])
                .with_markers([group_marker(i)])
                .with_marker_sizes([4.0]),
        )
    };
    let groups: Vec<String> = sc.curves.iter().map(|c| c.0.clone()).collect();
    let names = entity_names(&groups);
    for (i, (group, points)) in sc.curves.iter().enumerate() {
        let path = group_path("success_rate", &names[i]);
        style(rec, &path, i, group).map_err(e)?;
        for p in points {
            let Some(k) = key(p.x) else { continue };
            rec.set_time_sequence(success_tl, k);
            rec.log(path.clone(), &rerun::Scalars::single(p.percent))
                .map_err(e)?;
        }
    }
    rec.reset_time();
    // Final angles: histogram (static bars) and CDF (on its timeline).
    let angles = final_angles(rows);
    let (lo, hi) = (ANGLE_MIN.log10(), ANGLE_MAX.log10());
    let bins = ((hi - lo) / HIST_BIN).ceil() as usize;
    let groups = angles.len().max(1) as f64;
    for (i, (group, v)) in angles.iter().enumerate() {
        if v.is_empty() {
            continue;
        }
        let n = v.len() as f64;
        let mut counts = vec![0.0f64; bins];
        for a in v {
            let b = ((a.log10() - lo) / HIST_BIN).floor().max(0.0) as usize;
            counts[b.min(bins - 1)] += 1.0;
        }
        let pct: Vec<f64> = counts.iter().map(|c| 100.0 * c / n).collect();
        // Bars of the groups side by side within a bin.
        let w = HIST_BIN / groups;
        let abscissa: Vec<f64> = (0..bins)
            .map(|b| lo + b as f64 * HIST_BIN + (i as f64 + 0.5) * w)
            .collect();
        let c = group_colour(i);
        rec.log_static(
            group_path("final_angle_hist", &names[i]),
            &rerun::BarChart::new(pct)
                .with_abscissa(abscissa)
                .with_widths(vec![(0.9 * w) as f32; bins])
                .with_color(rerun::Color::from_rgb(c[0], c[1], c[2])),
        )
        .map_err(e)?;
        let path = group_path("final_angle_cdf", &names[i]);
        rec.log_static(
            path.clone(),
            &rerun::SeriesLines::new()
                .with_names([group.as_str()])
                .with_colors([c])
                .with_widths([2.5]),
        )
        .map_err(e)?;
        for k in (CDF_SPAN.0..=CDF_SPAN.1).step_by(5) {
            let at = 10f64.powf(k as f64 / 100.0);
            let below = v.iter().filter(|a| **a <= at * (1.0 + 1e-12)).count();
            rec.set_time_sequence(CDF_TIMELINE, k);
            rec.log(
                path.clone(),
                &rerun::Scalars::single(100.0 * below as f64 / n),
            )
            .map_err(e)?;
        }
    }
    rec.reset_time();
    let span = (
        keys.iter().map(|k| k.1).min().unwrap_or(0),
        keys.iter().map(|k| k.1).max().unwrap_or(1),
    );
    Ok((timeline, span))
}

/// A view's property `name` (an archetype), logged at `view/<id>/<name>`.
fn view_property(
    props: &mut Properties,
    view: &ContainerLike,
    name: &str,
    what: &dyn AsComponents,
) {
    if let ContainerLike::View(v) = view {
        let base = v.blueprint_path().to_string();
        let base = base.trim_start_matches('/');
        props.push((format!("{base}/{name}"), what.as_serialized_batches()));
    }
}

/// A time series view showing x in `[lo, hi]` (padded) and 0–100 %.
fn series_view(
    name: String,
    origin: &str,
    (lo, hi): (i64, i64),
    props: &mut Properties,
) -> ContainerLike {
    let view: ContainerLike = TimeSeriesView::new(name)
        .with_origin(origin)
        .with_contents([format!("{origin}/**")])
        .into();
    // The viewer otherwise shows about ±1000 around the time cursor.
    let pad = ((hi - lo) / 20).max(1);
    let range = TimeRange {
        start: TimeRangeBoundary::Absolute(TimeInt(lo - pad)),
        end: TimeRangeBoundary::Absolute(TimeInt(hi + pad)),
    };
    let time = TimeAxis::new().with_view_range(range);
    view_property(props, &view, "TimeAxis", &time);
    let scalar = ScalarAxis::new().with_range([-3.0, 103.0]);
    view_property(props, &view, "ScalarAxis", &scalar);
    view
}

/// The layout (see the module doc) and its view properties; `span`: the
/// success-rate timeline's first and last key.
fn blueprint(meta: &ResultsMeta, timeline: &str, span: (i64, i64)) -> (Blueprint, Properties) {
    let mut props = Properties::new();
    let x = if meta.x.is_empty() { "x" } else { &meta.x };
    let success = series_view(
        format!("Success rate (%) against {x} (timeline {timeline})"),
        "/success_rate",
        span,
        &mut props,
    );
    let hist: ContainerLike =
        BarChartView::new("Final angle: % of each group's cases per bin of log10(degrees)")
            .with_origin("/final_angle_hist")
            .with_contents(["/final_angle_hist/**"])
            .into();
    let cdf = series_view(
        format!("Final-angle CDF (%): choose the timeline {CDF_TIMELINE} (100·log10 degrees)"),
        "/final_angle_cdf",
        CDF_SPAN,
        &mut props,
    );
    let summary: ContainerLike = TextDocumentView::new("Summary")
        .with_origin("/summary")
        .with_contents(["/summary"])
        .into();
    let top = Horizontal::new([success, Tabs::new([hist, cdf]).into()]);
    let bp = quiet_blueprint(
        Vertical::new([top.into(), summary]).with_row_shares([0.7, 0.3]),
        timeline,
        PlayState::Paused,
    );
    (bp, props)
}

/// Writes the comparison recording of a sweep's results to `out` (see the
/// module doc), creating its directory. Empty results write a recording
/// with only the summary. On an error the partial file is removed.
pub fn write_comparison(meta: &ResultsMeta, rows: &[Row], out: &Path) -> Result<(), String> {
    let fail = |m: String| format!("{}: {m}", out.display());
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| fail(e.to_string()))?;
    }
    let rec = rerun::RecordingStreamBuilder::new("dynservo")
        .recording_id(format!("sweep-{}-{}", meta.sweep, meta.fingerprint))
        .recording_started(rerun::datatypes::TimeInt(0))
        .save(out)
        .map_err(|e| fail(e.to_string()))?;
    rec.set_log_time_enabled(false);
    rec.set_log_tick_enabled(false);
    let result = log_all(&rec, meta, rows).and_then(|(timeline, span)| {
        let (bp, props) = blueprint(meta, &timeline, span);
        send_with_properties(&rec, &bp, props)?;
        rec.flush_blocking().map_err(|e| e.to_string())
    });
    rec.disconnect();
    drop(rec);
    if let Err(m) = result {
        let _ = std::fs::remove_file(out);
        return Err(fail(m));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::study::figure::tests::{basin_rows, map_rows, row};
    use re_log_encoding::Decoder;
    use rerun::external::re_log_types::LogMsg;
    use rerun::log::Chunk;
    use std::collections::BTreeMap;
    use std::path::PathBuf;

    fn tmp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("dynservo-compare-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d.join(name)
    }

    /// What a recording holds: per entity, its scalars on `timeline`
    /// (sorted), and whether a blueprint came with it.
    struct Read {
        entities: Vec<EntityPath>,
        series: BTreeMap<EntityPath, Vec<(i64, f64)>>,
        blueprint_messages: usize,
    }

    fn read(path: &Path, timeline: &str) -> Read {
        let f = std::io::BufReader::new(std::fs::File::open(path).unwrap());
        let decoder = Decoder::<LogMsg>::decode_eager(f).unwrap();
        let mut out = Read {
            entities: Vec::new(),
            series: BTreeMap::new(),
            blueprint_messages: 0,
        };
        let scalar = rerun::Scalars::descriptor_scalars().component;
        for msg in decoder {
            let msg = msg.unwrap();
            if msg.store_id().is_blueprint() {
                out.blueprint_messages += 1;
                continue;
            }
            let LogMsg::ArrowMsg(_, arrow) = msg else {
                continue;
            };
            let chunk = Chunk::from_arrow_msg(&arrow).unwrap();
            let ent = chunk.entity_path().clone();
            if ent.to_string().starts_with("/__") {
                continue;
            }
            if !out.entities.contains(&ent) {
                out.entities.push(ent.clone());
            }
            let times: Vec<i64> = chunk
                .iter_component_indices(TimelineName::try_new(timeline).unwrap(), scalar)
                .map(|(t, _)| t.as_i64())
                .collect();
            let values: Vec<f64> = chunk
                .iter_slices::<f64>(scalar)
                .map(|s| s.first().copied().unwrap_or(f64::NAN))
                .collect();
            if !times.is_empty() {
                out.series
                    .entry(ent)
                    .or_default()
                    .extend(times.into_iter().zip(values));
            }
        }
        for s in out.series.values_mut() {
            s.sort_by_key(|p| p.0);
        }
        out
    }

    #[test]
    fn group_names_become_distinct_plain_path_parts() {
        let groups = [
            "robot-foe · discrete",
            "vel22/discrete [λ=0.5]",
            "",
            "robot-foe  discrete",
        ]
        .map(String::from);
        assert_eq!(
            entity_names(&groups),
            [
                "robot-foe_discrete",
                "vel22_discrete_0.5",
                "group",
                "robot-foe_discrete_2"
            ]
        );
        assert_eq!(group_path("success_rate", "a.b").len(), 2);
    }

    #[test]
    fn timelines_scale_to_distinct_integers() {
        assert_eq!(timeline_scale(&[1.0, 2.0, 10.0]), 1);
        assert_eq!(timeline_scale(&[7.75, 13.25]), 100);
        assert_eq!(timeline_scale(&[0.05, 0.1, 0.2]), 100);
        // 0.0316 → 32 would be 1.2% off: 316 at 10⁴.
        assert_eq!(timeline_scale(&[0.01, 0.0316, 0.1]), 10_000);
        let (m, rows) = map_rows();
        let (tl, keys) = success_timeline(&success_curves(&m, &rows));
        assert_eq!(tl, "law.lambda_log10_x1000");
        assert_eq!(keys.len(), 10);
        assert_eq!(keys[0].1, (0.05f64.log10() * 1000.0).round() as i64);
        let (m, rows) = basin_rows();
        let (tl, _) = success_timeline(&success_curves(&m, &rows));
        assert!(tl.starts_with("initial_angle_deg_x"), "{tl}");
    }

    #[test]
    fn the_recording_has_one_entity_per_group_with_its_curve() {
        let (mut m, mut rows) = basin_rows();
        // A group name that needs escaping.
        for r in rows
            .iter_mut()
            .filter(|r| r.group.starts_with("kinematic-vel22"))
        {
            r.group = "vel22/discrete [λ=0.5]".into();
        }
        m.sweep = "basin compare".into();
        let out = tmp("basin.rrd");
        write_comparison(&m, &rows, &out).unwrap();
        // The project's reader accepts it (complete, with its footer).
        let ins = crate::record::inspect::read(&out).unwrap();
        assert!(ins.entities.contains("summary"));
        let sc = success_curves(&m, &rows);
        let (tl, keys) = success_timeline(&sc);
        let r = read(&out, &tl);
        assert!(r.blueprint_messages > 0, "no blueprint");
        let groups: Vec<String> = sc.curves.iter().map(|c| c.0.clone()).collect();
        let names = entity_names(&groups);
        assert_eq!(names[3], "vel22_discrete_0.5");
        for ((group, points), name) in sc.curves.iter().zip(&names) {
            let path = group_path("success_rate", name);
            assert!(r.entities.contains(&path), "{path} missing");
            for kind in ["final_angle_hist", "final_angle_cdf"] {
                assert!(r.entities.contains(&group_path(kind, name)));
            }
            let got = &r.series[&path];
            let want: Vec<(i64, f64)> = points
                .iter()
                .map(|p| (keys.iter().find(|k| k.0 == p.x).unwrap().1, p.percent))
                .collect();
            assert_eq!(got, &want, "{group}");
        }
        // 4 groups × 3 kinds + the summary.
        assert_eq!(r.entities.len(), 13, "{:?}", r.entities);
        // The CDF ends at 100% for every group.
        let cdf = read(&out, CDF_TIMELINE);
        for name in &names {
            let s = &cdf.series[&group_path("final_angle_cdf", name)];
            assert_eq!(s.last().unwrap(), &(225, 100.0));
            assert!(s.windows(2).all(|w| w[0].1 <= w[1].1), "monotone");
        }
    }

    #[test]
    fn empty_and_failed_results_write_a_summary() {
        let (m, _) = basin_rows();
        let out = tmp("empty.rrd");
        write_comparison(&m, &[], &out).unwrap();
        let ins = crate::record::inspect::read(&out).unwrap();
        assert_eq!(ins.entities.iter().collect::<Vec<_>>(), ["summary"]);
        let mut e = row("", vec![], false);
        e.status = "error".into();
        let out = tmp("error.rrd");
        write_comparison(&m, &[e], &out).unwrap();
        assert!(crate::record::inspect::read(&out).is_ok());
    }

    /// Writes the sample comparisons for a look in the viewer:
    /// `cargo test --lib study::compare::tests::sample_recordings -- --ignored`.
    #[test]
    #[ignore = "writes /tmp/compare-basin.rrd and /tmp/compare-map.rrd"]
    fn sample_recordings() {
        let (m, rows) = basin_rows();
        write_comparison(&m, &rows, Path::new("/tmp/compare-basin.rrd")).unwrap();
        let (m, rows) = map_rows();
        write_comparison(&m, &rows, Path::new("/tmp/compare-map.rrd")).unwrap();
    }
}
