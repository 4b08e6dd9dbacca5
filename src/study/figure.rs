//! The sweep report: one PNG that draws a sweep's results at a glance.
//!
//! - **Success rate** (% of converged cases) against the report's x column
//!   (`ResultsMeta::x`), one curve per group. `initial_angle_deg`, and any
//!   column with more than 20 distinct values, is cut into 10 equal bins
//!   over the observed range (points at the bin centres); otherwise each
//!   distinct value is a point (log x axis when all are positive and span a
//!   ratio above 20; text columns are categories).
//! - **Final-angle distribution**: the empirical CDF of the final angle
//!   between the translation and the optical axis per group, on a log axis
//!   clamped to 0.01°–180°, with the 2° band of `time_to_2deg_s`
//!   ([`WITHIN_DEG`]) as a dashed line.
//! - **Map** (only with `[report] map = [x, y]`): the outcome over the two
//!   swept columns' grid, the cell colour the median final angle (green
//!   below 2°, red above), cells where some or no run converged crossed.
//!   When one column is `law.lambda`, the curve `λ·τc = 1` (τc: the median
//!   true time to contact `Z0/W` of the other column's value) is the
//!   stability bound of the discrete law of Eq. 20 (kinematic world).
//!
//! A case that could not run (`status = "error"`) is a failure; the title
//! and the legend count them. Drawn with plotters in the bundled font of
//! [`crate::plot`] and encoded by the same PNG encoder.

use super::row::{ResultsMeta, Row, WITHIN_DEG};
use super::value::{short_float, Cell};
use crate::plot::{encode_png, register_font, PALETTE};
use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint, Ranged};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// Width of the report, pixels.
pub const WIDTH: u32 = 1600;
/// Height of the report, pixels.
pub const HEIGHT: u32 = 1000;

/// The smallest final angle drawn, degrees (smaller ones are drawn here).
pub(crate) const ANGLE_MIN: f64 = 0.01;
/// The largest final angle drawn, degrees.
pub(crate) const ANGLE_MAX: f64 = 180.0;
/// Above this many distinct values an x column is binned.
const MAX_DISTINCT: usize = 20;
/// Bins of a binned x column.
const BINS: usize = 10;
/// Ratio max/min above which positive values get a log axis.
const LOG_RATIO: f64 = 20.0;

// ---------------------------------------------------------------------------
// What is drawn (shared with `compare`).

/// Whether a case counts as a success.
pub(crate) fn succeeded(row: &Row) -> bool {
    row.converged && row.status != "error"
}

/// One group's counts.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct GroupStats {
    /// Group label.
    pub name: String,
    /// Cases.
    pub cases: usize,
    /// Converged cases.
    pub converged: usize,
    /// Cases that could not run.
    pub errors: usize,
}

/// The groups of `rows` in order of first appearance, with their counts.
pub(crate) fn group_stats(rows: &[Row]) -> Vec<GroupStats> {
    let mut out: Vec<GroupStats> = Vec::new();
    for r in rows {
        let i = match out.iter().position(|g| g.name == r.group) {
            Some(i) => i,
            None => {
                out.push(GroupStats {
                    name: r.group.clone(),
                    cases: 0,
                    converged: 0,
                    errors: 0,
                });
                out.len() - 1
            }
        };
        let g = &mut out[i];
        g.cases += 1;
        g.converged += usize::from(succeeded(r));
        g.errors += usize::from(r.status == "error");
    }
    out
}

/// The colour of group `i` (the project's figure palette, then two more).
pub(crate) fn group_colour(i: usize) -> [u8; 3] {
    const MORE: [[u8; 3]; 2] = [[23, 190, 207], [188, 189, 34]];
    let n = PALETTE.len() + MORE.len();
    match i % n {
        k if k < PALETTE.len() => PALETTE[k],
        k => MORE[k - PALETTE.len()],
    }
}

/// A value of a row on an axis: a number, or a category (text column).
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum XValue {
    /// A finite number.
    Num(f64),
    /// Text.
    Cat(String),
}

fn finite(v: Option<f64>) -> Option<XValue> {
    v.filter(|v| v.is_finite()).map(XValue::Num)
}

/// The value of `name` for `row`: a row field (`initial_angle_deg`,
/// `final_angle_deg`, `tau_c_s`, `time_to_2deg_s`, `iterations`) or the
/// swept column of that name. `None` when the row has no value.
pub(crate) fn row_value(meta: &ResultsMeta, row: &Row, name: &str) -> Option<XValue> {
    match name {
        "initial_angle_deg" => finite(row.initial_angle_deg),
        "final_angle_deg" => finite(row.final_angle_deg),
        "tau_c_s" => finite(row.tau_c_s),
        "time_to_2deg_s" => finite(row.time_to_2deg_s),
        "iterations" => finite(row.iterations.map(f64::from)),
        _ => {
            let i = meta.columns.iter().position(|c| c.name == name)?;
            match row.values.get(i)? {
                Cell::Int(v) => finite(Some(*v as f64)),
                Cell::Float(v) => finite(Some(*v)),
                Cell::Str(s) => Some(XValue::Cat(s.clone())),
                Cell::Bool(b) => Some(XValue::Cat(b.to_string())),
                Cell::Null => None,
            }
        }
    }
}

/// Whether `name` names something [`row_value`] can read.
fn known_column(meta: &ResultsMeta, name: &str) -> bool {
    matches!(
        name,
        "initial_angle_deg" | "final_angle_deg" | "tau_c_s" | "time_to_2deg_s" | "iterations"
    ) || meta.columns.iter().any(|c| c.name == name)
}

/// Whether positive values get a log axis: they span a ratio above 20, or
/// (at least 4 values spanning more than 4×) their steps are more even in
/// log than in linear space (a grid such as 2, 3, 4, 6, 8, 10, 14, 20).
pub(crate) fn log_spaced(values: &[f64]) -> bool {
    let (lo, hi) = min_max(values);
    if values.is_empty() || lo <= 0.0 {
        return false;
    }
    if hi / lo > LOG_RATIO {
        return true;
    }
    let d = distinct(values.to_vec());
    if d.len() < 4 || hi / lo <= 4.0 {
        return false;
    }
    let spread = |v: Vec<f64>| {
        let steps: Vec<f64> = v.windows(2).map(|w| w[1] - w[0]).collect();
        let n = steps.len() as f64;
        let mean = steps.iter().sum::<f64>() / n;
        let var = steps.iter().map(|s| (s - mean).powi(2)).sum::<f64>() / n;
        var.sqrt() / mean
    };
    spread(d.iter().map(|v| v.log10()).collect()) < spread(d)
}

fn min_max(values: &[f64]) -> (f64, f64) {
    values
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        })
}

/// Sorted distinct values.
fn distinct(mut v: Vec<f64>) -> Vec<f64> {
    v.sort_by(f64::total_cmp);
    v.dedup();
    v
}

/// How the x column of the success-rate panel is cut into points.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum XKind {
    /// Equal bins over `[lo, lo + count·width]`; points at their centres.
    Bins {
        /// Lower end of the first bin.
        lo: f64,
        /// Bin width.
        width: f64,
        /// Number of bins.
        count: usize,
    },
    /// One point per distinct value, on a log axis when `log`.
    Distinct {
        /// Log axis.
        log: bool,
    },
    /// Text values: one point per category, at x = its index.
    Categories(Vec<String>),
}

/// One point of a success-rate curve.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct SuccessPoint {
    /// x position (bin centre, value or category index).
    pub x: f64,
    /// Converged cases, % of `n`.
    pub percent: f64,
    /// Cases at this point.
    pub n: usize,
}

/// The success-rate curves of a sweep.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct SuccessCurves {
    /// The x column.
    pub x_name: String,
    /// How x is cut.
    pub kind: XKind,
    /// The x positions that have cases, sorted.
    pub xs: Vec<f64>,
    /// One curve per group, in [`group_stats`] order (possibly empty).
    pub curves: Vec<(String, Vec<SuccessPoint>)>,
    /// Cases without an x value (not drawn).
    pub without_x: usize,
}

impl SuccessCurves {
    /// Whether the x axis is logarithmic.
    pub fn log_x(&self) -> bool {
        matches!(self.kind, XKind::Distinct { log: true })
    }
}

/// The success rate of each group against `meta.x` (see the module doc).
pub(crate) fn success_curves(meta: &ResultsMeta, rows: &[Row]) -> SuccessCurves {
    let x_name = meta.x.clone();
    let values: Vec<Option<XValue>> = rows.iter().map(|r| row_value(meta, r, &x_name)).collect();
    let without_x = values.iter().filter(|v| v.is_none()).count();
    let any_cat = values.iter().any(|v| matches!(v, Some(XValue::Cat(_))));
    // The x position of each row.
    let (kind, pos): (XKind, Vec<Option<f64>>) = if any_cat {
        let label = |v: &XValue| match v {
            XValue::Num(x) => short_float(*x),
            XValue::Cat(s) => s.clone(),
        };
        let mut cats: Vec<String> = Vec::new();
        for v in values.iter().flatten() {
            let l = label(v);
            if !cats.contains(&l) {
                cats.push(l);
            }
        }
        let pos = values
            .iter()
            .map(|v| {
                v.as_ref()
                    .and_then(|v| cats.iter().position(|c| *c == label(v)))
                    .map(|i| i as f64)
            })
            .collect();
        (XKind::Categories(cats), pos)
    } else {
        let nums: Vec<Option<f64>> = values
            .iter()
            .map(|v| match v {
                Some(XValue::Num(x)) => Some(*x),
                _ => None,
            })
            .collect();
        let d = distinct(nums.iter().flatten().copied().collect());
        if x_name == "initial_angle_deg" || d.len() > MAX_DISTINCT {
            let (lo, hi) = min_max(&d);
            let count = if hi > lo { BINS } else { 1 };
            let width = if hi > lo {
                (hi - lo) / BINS as f64
            } else {
                1.0
            };
            let lo = if hi > lo { lo } else { lo - 0.5 };
            let pos = nums
                .iter()
                .map(|x| {
                    x.map(|x| {
                        let i = (((x - lo) / width).floor().max(0.0) as usize).min(count - 1);
                        lo + (i as f64 + 0.5) * width
                    })
                })
                .collect();
            (XKind::Bins { lo, width, count }, pos)
        } else {
            let log = log_spaced(&d);
            (XKind::Distinct { log }, nums)
        }
    };
    let xs = distinct(pos.iter().flatten().copied().collect());
    let curves = group_stats(rows)
        .into_iter()
        .map(|g| {
            let points = xs
                .iter()
                .filter_map(|&x| {
                    let at: Vec<&Row> = rows
                        .iter()
                        .zip(&pos)
                        .filter(|(r, p)| r.group == g.name && **p == Some(x))
                        .map(|(r, _)| r)
                        .collect();
                    (!at.is_empty()).then(|| SuccessPoint {
                        x,
                        percent: 100.0 * at.iter().filter(|r| succeeded(r)).count() as f64
                            / at.len() as f64,
                        n: at.len(),
                    })
                })
                .collect();
            (g.name, points)
        })
        .collect();
    SuccessCurves {
        x_name,
        kind,
        xs,
        curves,
        without_x,
    }
}

/// The final angles of each group (in [`group_stats`] order), clamped to
/// [`ANGLE_MIN`]–[`ANGLE_MAX`] and sorted; cases without one are left out.
pub(crate) fn final_angles(rows: &[Row]) -> Vec<(String, Vec<f64>)> {
    group_stats(rows)
        .into_iter()
        .map(|g| {
            let mut v: Vec<f64> = rows
                .iter()
                .filter(|r| r.group == g.name)
                .filter_map(|r| r.final_angle_deg)
                .filter(|a| !a.is_nan())
                .map(|a| a.clamp(ANGLE_MIN, ANGLE_MAX))
                .collect();
            v.sort_by(f64::total_cmp);
            (g.name, v)
        })
        .collect()
}

/// One cell of the map.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct MapCell {
    /// Index in `MapData::xs`.
    pub ix: usize,
    /// Index in `MapData::ys`.
    pub iy: usize,
    /// Cases in the cell.
    pub runs: usize,
    /// Converged cases.
    pub converged: usize,
    /// Median final angle (clamped), degrees; `None` when no case has one.
    pub median_angle: Option<f64>,
}

/// The map of the outcome over two swept columns.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct MapData {
    /// x column.
    pub x_name: String,
    /// y column.
    pub y_name: String,
    /// Distinct x values, sorted.
    pub xs: Vec<f64>,
    /// Distinct y values, sorted.
    pub ys: Vec<f64>,
    /// Log x axis.
    pub x_log: bool,
    /// Log y axis.
    pub y_log: bool,
    /// The cells that have cases.
    pub cells: Vec<MapCell>,
    /// `λ·τc = 1` at each value of the other column, `(x, y)` (when one
    /// column is `law.lambda` and τc is known).
    pub boundary: Option<Vec<(f64, f64)>>,
}

use super::outputs::median;

/// The map of `meta.report.map`; `Err` says why it cannot be drawn.
pub(crate) fn map_data(meta: &ResultsMeta, rows: &[Row]) -> Result<MapData, String> {
    let Some([xn, yn]) = &meta.report.map else {
        return Err("no [report] map".into());
    };
    for n in [xn, yn] {
        if !known_column(meta, n) {
            return Err(format!("column {n} is not in the results"));
        }
    }
    let num = |r: &Row, n: &str| match row_value(meta, r, n) {
        Some(XValue::Num(v)) => Some(v),
        _ => None,
    };
    let pts: Vec<(&Row, f64, f64)> = rows
        .iter()
        .filter_map(|r| Some((r, num(r, xn)?, num(r, yn)?)))
        .collect();
    if pts.is_empty() {
        return Err(format!("no case has numeric values of {xn} and {yn}"));
    }
    let xs = distinct(pts.iter().map(|p| p.1).collect());
    let ys = distinct(pts.iter().map(|p| p.2).collect());
    let mut cells = Vec::new();
    for (ix, &x) in xs.iter().enumerate() {
        for (iy, &y) in ys.iter().enumerate() {
            let at: Vec<&Row> = pts
                .iter()
                .filter(|p| p.1 == x && p.2 == y)
                .map(|p| p.0)
                .collect();
            if at.is_empty() {
                continue;
            }
            cells.push(MapCell {
                ix,
                iy,
                runs: at.len(),
                converged: at.iter().filter(|r| succeeded(r)).count(),
                median_angle: median(
                    at.iter()
                        .filter_map(|r| r.final_angle_deg)
                        .filter(|a| !a.is_nan())
                        .map(|a| a.clamp(ANGLE_MIN, ANGLE_MAX))
                        .collect(),
                ),
            });
        }
    }
    // λ·τc = 1: λ = 1/τc, τc the median over the other column's value.
    let lambda_is_x = xn == "law.lambda";
    let boundary = (lambda_is_x || yn == "law.lambda").then(|| {
        let others = if lambda_is_x { &ys } else { &xs };
        others
            .iter()
            .filter_map(|&o| {
                let tau = median(
                    pts.iter()
                        .filter(|p| (if lambda_is_x { p.2 } else { p.1 }) == o)
                        .filter_map(|p| p.0.tau_c_s)
                        .filter(|t| t.is_finite() && *t > 0.0)
                        .collect(),
                )?;
                Some(if lambda_is_x {
                    (1.0 / tau, o)
                } else {
                    (o, 1.0 / tau)
                })
            })
            .collect::<Vec<_>>()
    });
    Ok(MapData {
        x_name: xn.clone(),
        y_name: yn.clone(),
        x_log: log_spaced(&xs),
        y_log: log_spaced(&ys),
        xs,
        ys,
        cells,
        boundary: boundary.filter(|b| !b.is_empty()),
    })
}

// ---------------------------------------------------------------------------
// Axes: plotted in transformed space (log10 on a log axis), with the ticks
// chosen here (1–2–5 steps, decades, or the grid's own values).

#[derive(Debug, Clone)]
struct Axis {
    log: bool,
    /// Range, transformed.
    lo: f64,
    hi: f64,
    /// Tick positions (labelled), transformed.
    ticks: Vec<f64>,
    /// Light grid lines, transformed.
    light: Vec<f64>,
    /// Category labels (tick at each index).
    cats: Option<Vec<String>>,
    /// The lowest value stands for everything below it (clamped): "≤".
    floor: bool,
}

fn nice_step(raw: f64) -> f64 {
    let mag = 10f64.powf(raw.log10().floor());
    let f = raw / mag;
    mag * if f <= 1.0 {
        1.0
    } else if f <= 2.0 {
        2.0
    } else if f <= 5.0 {
        5.0
    } else {
        10.0
    }
}

fn steps(lo: f64, hi: f64, step: f64) -> Vec<f64> {
    let (a, b) = ((lo / step).ceil() as i64, (hi / step).floor() as i64);
    (a..=b).map(|k| k as f64 * step).collect()
}

impl Axis {
    /// A linear axis over `[lo, hi]` (data units).
    fn linear(lo: f64, hi: f64) -> Self {
        let (lo, hi) = if hi > lo {
            (lo, hi)
        } else {
            (lo - 0.5, hi + 0.5)
        };
        let step = nice_step((hi - lo) / 6.0);
        Self {
            log: false,
            lo,
            hi,
            ticks: steps(lo, hi, step),
            light: steps(lo, hi, step / 2.0),
            cats: None,
            floor: false,
        }
    }

    /// A log axis over `[lo, hi]` (data units, positive).
    fn log(lo: f64, hi: f64) -> Self {
        let (a, b) = (lo.log10(), hi.log10());
        let (a, b) = if b > a { (a, b) } else { (a - 0.5, b + 0.5) };
        let (d0, d1) = (a.ceil() as i64, b.floor() as i64);
        let decades: Vec<f64> = (d0..=d1).map(|d| d as f64).collect();
        let within = |v: &f64| *v >= a - 1e-9 && *v <= b + 1e-9;
        let multiples = |ms: &[f64]| -> Vec<f64> {
            ((d0 - 1)..=(d1 + 1))
                .flat_map(|d| ms.iter().map(move |m| d as f64 + m.log10()))
                .filter(within)
                .collect()
        };
        let ticks = if decades.len() >= 3 {
            let every = decades.len().div_ceil(7).max(1);
            decades.iter().copied().step_by(every).collect()
        } else if multiples(&[1.0, 2.0, 5.0]).len() >= 3 {
            multiples(&[1.0, 2.0, 5.0])
        } else {
            multiples(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0])
        };
        let light = if b - a <= 6.0 {
            multiples(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0])
        } else {
            decades
        };
        Self {
            log: true,
            lo: a,
            hi: b,
            ticks,
            light,
            cats: None,
            floor: false,
        }
    }

    /// An axis of categories at 0, 1, … n−1.
    fn categories(cats: Vec<String>) -> Self {
        let n = cats.len().max(1);
        Self {
            log: false,
            lo: -0.5,
            hi: n as f64 - 0.5,
            ticks: (0..n).map(|i| i as f64).collect(),
            light: Vec::new(),
            cats: Some(cats),
            floor: false,
        }
    }

    /// An axis whose ticks are the given values (a grid's cells), between
    /// the transformed `lo` and `hi`.
    fn with_value_ticks(mut self, values: &[f64]) -> Self {
        let every = values.len().div_ceil(MAX_DISTINCT).max(1);
        self.ticks = values.iter().step_by(every).map(|&v| self.t(v)).collect();
        self.light = Vec::new();
        self
    }

    /// A value in plotted (transformed) space.
    fn t(&self, v: f64) -> f64 {
        if self.log {
            v.log10()
        } else {
            v
        }
    }

    fn spec(&self) -> Ticked {
        Ticked {
            inner: (self.lo..self.hi).into(),
            ticks: self.ticks.clone(),
            light: self.light.clone(),
        }
    }

    fn label(&self, t: f64) -> String {
        if let Some(c) = &self.cats {
            let i = t.round();
            return match (i >= 0.0 && (t - i).abs() < 1e-6)
                .then(|| c.get(i as usize))
                .flatten()
            {
                Some(s) => s.clone(),
                None => String::new(),
            };
        }
        let v = if self.log { 10f64.powf(t) } else { t };
        if self.floor && (t - self.lo).abs() < 1e-9 {
            return format!("≤{}", short_float(v));
        }
        if v.abs() < 1e-12 * (self.hi - self.lo).abs().max(1e-300) {
            "0".into()
        } else {
            short_float(v)
        }
    }
}

/// A linear plotters coordinate with the ticks of an [`Axis`] (plotters'
/// own `WithKeyPoints` has no label formatter for `f64`).
struct Ticked {
    inner: RangedCoordf64,
    ticks: Vec<f64>,
    light: Vec<f64>,
}

impl Ranged for Ticked {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        self.inner.map(value, limit)
    }

    fn key_points<H: KeyPointHint>(&self, hint: H) -> Vec<f64> {
        if hint.weight().allow_light_points() {
            self.light.clone()
        } else {
            self.ticks.clone()
        }
    }

    fn range(&self) -> std::ops::Range<f64> {
        self.inner.range()
    }
}

// ---------------------------------------------------------------------------
// Drawing.

type Area<'b> = DrawingArea<BitMapBackend<'b>, Shift>;
type Chart<'a, 'b> = ChartContext<'a, BitMapBackend<'b>, Cartesian2d<Ticked, Ticked>>;

fn err<E: std::error::Error + Send + Sync>(e: DrawingAreaErrorKind<E>) -> String {
    e.to_string()
}

fn rgb(c: [u8; 3]) -> RGBColor {
    RGBColor(c[0], c[1], c[2])
}

/// "1 case", "3 cases".
fn cases(n: usize) -> String {
    if n == 1 {
        "1 case".into()
    } else {
        format!("{n} cases")
    }
}

/// A readable name for a column.
fn describe(name: &str) -> String {
    match name {
        "initial_angle_deg" => "initial angle between T and the optical axis (°)".into(),
        "final_angle_deg" => "final angle (°)".into(),
        "tau_c_s" => "true time to contact τc = Z0/W (s)".into(),
        "time_to_2deg_s" => "time to stay within 2° (s)".into(),
        "law.lambda" => "law.lambda (gain λ)".into(),
        _ => name.into(),
    }
}

/// Draws the marker of group `i` (a shape per group modulo 5) at `at`.
fn draw_marker<CT: CoordTranslate>(
    area: &DrawingArea<BitMapBackend<'_>, CT>,
    i: usize,
    at: CT::From,
    c: RGBColor,
) -> Result<(), String>
where
    CT::From: Clone,
{
    let base = EmptyElement::at(at);
    match i % 5 {
        0 => area.draw(&(base + Circle::new((0, 0), 6, c.filled()))),
        1 => area.draw(&(base + TriangleMarker::new((0, 0), 8, c.filled()))),
        2 => area.draw(&(base + Rectangle::new([(-5, -5), (5, 5)], c.filled()))),
        3 => area.draw(&(base + Polygon::new(vec![(0, -7), (7, 0), (0, 7), (-7, 0)], c.filled()))),
        _ => area.draw(&(base + Cross::new((0, 0), 6, c.stroke_width(3)))),
    }
    .map_err(err)
}

/// Group `i`'s line is dashed after the first ten colours.
fn dashed(i: usize) -> bool {
    i >= PALETTE.len() + 2
}

fn chart<'a, 'b>(
    area: &'a Area<'b>,
    title: &str,
    xa: &Axis,
    ya: &Axis,
    x_desc: &str,
    y_desc: &str,
) -> Result<Chart<'a, 'b>, String> {
    // Room for the longest y tick label (e.g. `0.009239`) beside the axis title.
    let longest = ya
        .ticks
        .iter()
        .map(|v| ya.label(*v).chars().count())
        .max()
        .unwrap_or(3) as u32;
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 24))
        .margin(12)
        .margin_right(24)
        .x_label_area_size(54)
        .y_label_area_size(44 + 10 * longest)
        .build_cartesian_2d(xa.spec(), ya.spec())
        .map_err(err)?;
    let fx = |v: &f64| xa.label(*v);
    let fy = |v: &f64| ya.label(*v);
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .label_style(("sans-serif", 17))
        .axis_desc_style(("sans-serif", 19))
        .light_line_style(RGBColor(240, 240, 240))
        .bold_line_style(RGBColor(212, 212, 212))
        .x_label_formatter(&fx)
        .y_label_formatter(&fy)
        .draw()
        .map_err(err)?;
    Ok(chart)
}

/// A note in the middle of a chart (an empty panel says why).
fn note(chart: &mut Chart<'_, '_>, xa: &Axis, ya: &Axis, text: &str) -> Result<(), String> {
    let style = ("sans-serif", 20)
        .into_font()
        .color(&RGBColor(110, 110, 110))
        .pos(Pos::new(HPos::Center, VPos::Center));
    chart
        .draw_series(std::iter::once(Text::new(
            text.to_string(),
            (0.5 * (xa.lo + xa.hi), 0.5 * (ya.lo + ya.hi)),
            style,
        )))
        .map_err(err)?;
    Ok(())
}

/// Draws a polyline of group `i` (solid or dashed).
fn group_line(
    chart: &mut Chart<'_, '_>,
    i: usize,
    points: Vec<(f64, f64)>,
    width: u32,
) -> Result<(), String> {
    let style = rgb(group_colour(i)).stroke_width(width);
    if dashed(i) {
        chart
            .draw_series(DashedLineSeries::new(points, 10, 6, style))
            .map_err(err)?;
    } else {
        chart
            .draw_series(LineSeries::new(points, style))
            .map_err(err)?;
    }
    Ok(())
}

fn draw_success(area: &Area<'_>, sc: &SuccessCurves) -> Result<(), String> {
    let (lo, hi) = min_max(&sc.xs);
    let xa = match &sc.kind {
        XKind::Categories(c) => Axis::categories(c.clone()),
        _ if sc.xs.is_empty() => Axis::linear(0.0, 1.0),
        XKind::Bins { lo, width, count } => Axis::linear(*lo, lo + width * *count as f64),
        XKind::Distinct { log: true } => Axis::log(lo / 1.3, hi * 1.3),
        XKind::Distinct { log: false } => {
            let pad = if hi > lo {
                0.05 * (hi - lo)
            } else {
                (0.1 * lo.abs()).max(0.5)
            };
            Axis::linear(lo - pad, hi + pad)
        }
    };
    let ya = Axis::linear(-4.0, 104.0);
    let ns: Vec<usize> = sc
        .curves
        .iter()
        .flat_map(|(_, p)| p.iter().map(|p| p.n))
        .collect();
    let title = match (ns.iter().min(), ns.iter().max()) {
        (Some(a), Some(b)) if a == b => format!("Success rate ({} per point)", cases(*a)),
        (Some(a), Some(b)) => format!("Success rate ({a}–{b} cases per point)"),
        _ => "Success rate".to_string(),
    };
    let mut x_desc = describe(&sc.x_name);
    if let XKind::Bins { width, count, .. } = sc.kind {
        x_desc.push_str(&format!(", {count} bins of {}", short_float(width)));
    }
    if sc.without_x > 0 {
        x_desc.push_str(&format!(" ({} without a value)", cases(sc.without_x)));
    }
    let mut chart = chart(area, &title, &xa, &ya, &x_desc, "converged (%)")?;
    if ns.is_empty() {
        let why = if sc.x_name.is_empty() {
            "no x column".to_string()
        } else {
            format!("no case has a value of {}", sc.x_name)
        };
        return note(&mut chart, &xa, &ya, &why);
    }
    for (i, (_, pts)) in sc.curves.iter().enumerate() {
        let xy: Vec<(f64, f64)> = pts.iter().map(|p| (xa.t(p.x), p.percent)).collect();
        group_line(&mut chart, i, xy.clone(), 3)?;
        let c = rgb(group_colour(i));
        for p in xy {
            draw_marker(chart.plotting_area(), i, p, c)?;
        }
    }
    Ok(())
}

fn draw_cdf(area: &Area<'_>, angles: &[(String, Vec<f64>)]) -> Result<(), String> {
    let mut xa = Axis::log(ANGLE_MIN, ANGLE_MAX);
    xa.floor = true;
    let ya = Axis::linear(-3.0, 103.0);
    let mut chart = chart(
        area,
        "Final angle between T and the optical axis (empirical CDF)",
        &xa,
        &ya,
        "final angle (°, log scale, clamped to 0.01–180)",
        "cases at or below (%)",
    )?;
    let (t2, t0, t1) = (xa.t(WITHIN_DEG), xa.lo, xa.hi);
    chart
        .draw_series(DashedLineSeries::new(
            vec![(t2, 0.0), (t2, 100.0)],
            8,
            6,
            RGBColor(60, 60, 60).stroke_width(2),
        ))
        .map_err(err)?;
    chart
        .draw_series(std::iter::once(Text::new(
            format!("{}°", short_float(WITHIN_DEG)),
            (t2 + 0.04, 101.0),
            ("sans-serif", 18)
                .into_font()
                .color(&RGBColor(60, 60, 60))
                .pos(Pos::new(HPos::Left, VPos::Top)),
        )))
        .map_err(err)?;
    if angles.iter().all(|(_, v)| v.is_empty()) {
        return note(&mut chart, &xa, &ya, "no case has a final angle");
    }
    for (i, (_, v)) in angles.iter().enumerate() {
        if v.is_empty() {
            continue;
        }
        let n = v.len() as f64;
        let mut pts = vec![(t0, 0.0)];
        for (k, a) in v.iter().enumerate() {
            let t = xa.t(*a);
            pts.push((t, 100.0 * k as f64 / n));
            pts.push((t, 100.0 * (k + 1) as f64 / n));
        }
        pts.push((t1, 100.0));
        group_line(&mut chart, i, pts, 3)?;
    }
    // Each group's share within 2°, marked on the dashed line.
    for (i, (_, v)) in angles.iter().enumerate() {
        if !v.is_empty() {
            let within = v.iter().filter(|a| **a <= WITHIN_DEG).count();
            let pct = 100.0 * within as f64 / v.len() as f64;
            draw_marker(chart.plotting_area(), i, (t2, pct), rgb(group_colour(i)))?;
        }
    }
    Ok(())
}

/// The colour of a final angle: green below 2°, pale yellow at 2°, red
/// towards 180° (log scale).
pub(crate) fn angle_colour(angle_deg: f64) -> [u8; 3] {
    let t = angle_deg.clamp(ANGLE_MIN, ANGLE_MAX).log10();
    let (a, m, b) = (ANGLE_MIN.log10(), WITHIN_DEG.log10(), ANGLE_MAX.log10());
    let stops: [(f64, [f64; 3]); 5] = [
        (a, [0.0, 104.0, 55.0]),
        (0.5 * (a + m), [102.0, 189.0, 99.0]),
        (m, [255.0, 255.0, 191.0]),
        (0.5 * (m + b), [244.0, 109.0, 67.0]),
        (b, [165.0, 0.0, 38.0]),
    ];
    for w in stops.windows(2) {
        let ((t0, c0), (t1, c1)) = (w[0], w[1]);
        if t <= t1 {
            let f = ((t - t0) / (t1 - t0)).clamp(0.0, 1.0);
            return [0, 1, 2].map(|k| (c0[k] + f * (c1[k] - c0[k])).round() as u8);
        }
    }
    [165, 0, 38]
}

/// Cell edges (transformed) of sorted transformed centres.
fn edges(ts: &[f64], log: bool, raw: &[f64]) -> Vec<f64> {
    match ts {
        [] => vec![0.0, 1.0],
        [t] => {
            let h = if log {
                0.15
            } else {
                (0.1 * raw[0].abs()).max(0.5)
            };
            vec![t - h, t + h]
        }
        _ => {
            let n = ts.len();
            let mut e = vec![ts[0] - 0.5 * (ts[1] - ts[0])];
            e.extend(ts.windows(2).map(|w| 0.5 * (w[0] + w[1])));
            e.push(ts[n - 1] + 0.5 * (ts[n - 1] - ts[n - 2]));
            e
        }
    }
}

/// The part of segment `p`–`q` inside the box (Liang–Barsky).
fn clip(p: (f64, f64), q: (f64, f64), bx: (f64, f64), by: (f64, f64)) -> Option<[(f64, f64); 2]> {
    let (dx, dy) = (q.0 - p.0, q.1 - p.1);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (pk, qk) in [
        (-dx, p.0 - bx.0),
        (dx, bx.1 - p.0),
        (-dy, p.1 - by.0),
        (dy, by.1 - p.1),
    ] {
        if pk == 0.0 {
            if qk < 0.0 {
                return None;
            }
        } else {
            let r = qk / pk;
            if pk < 0.0 {
                t0 = t0.max(r);
            } else {
                t1 = t1.min(r);
            }
        }
    }
    (t0 <= t1).then_some({
        [
            (p.0 + t0 * dx, p.1 + t0 * dy),
            (p.0 + t1 * dx, p.1 + t1 * dy),
        ]
    })
}

/// The boundary in plotted space, extended to the grid's edges along the
/// other column, clipped to the chart.
fn boundary_segments(md: &MapData, xa: &Axis, ya: &Axis, b: &[(f64, f64)]) -> Vec<[(f64, f64); 2]> {
    let lambda_is_x = md.x_name == "law.lambda";
    // (along, across): along = the other column, across = λ.
    let mut pts: Vec<(f64, f64)> = b
        .iter()
        .filter(|(x, y)| (!xa.log || *x > 0.0) && (!ya.log || *y > 0.0))
        .map(|&(x, y)| {
            let (px, py) = (xa.t(x), ya.t(y));
            if lambda_is_x {
                (py, px)
            } else {
                (px, py)
            }
        })
        .collect();
    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
    let along = if lambda_is_x { ya } else { xa };
    let (lo, hi) = (along.lo, along.hi);
    match pts.len() {
        0 => return Vec::new(),
        1 => {
            let v = pts[0].1;
            pts = vec![(lo, v), (hi, v)];
        }
        n => {
            let ext = |a: (f64, f64), b: (f64, f64), to: f64| {
                let s = (b.1 - a.1) / (b.0 - a.0);
                (to, a.1 + s * (to - a.0))
            };
            let first = ext(pts[0], pts[1], lo);
            let last = ext(pts[n - 2], pts[n - 1], hi);
            pts.insert(0, first);
            pts.push(last);
        }
    }
    let back = |p: (f64, f64)| if lambda_is_x { (p.1, p.0) } else { p };
    pts.windows(2)
        .filter_map(|w| clip(back(w[0]), back(w[1]), (xa.lo, xa.hi), (ya.lo, ya.hi)))
        .collect()
}

fn map_axis(values: &[f64], log: bool) -> (Axis, Vec<f64>) {
    let ts: Vec<f64> = values
        .iter()
        .map(|&v| if log { v.log10() } else { v })
        .collect();
    let e = edges(&ts, log, values);
    let (lo, hi) = (e[0], e[e.len() - 1]);
    let axis = if log {
        Axis::log(10f64.powf(lo), 10f64.powf(hi))
    } else {
        Axis::linear(lo, hi)
    };
    (axis.with_value_ticks(values), e)
}

fn draw_map(area: &Area<'_>, side: &Area<'_>, md: &MapData) -> Result<(), String> {
    let (xa, xe) = map_axis(&md.xs, md.x_log);
    let (ya, ye) = map_axis(&md.ys, md.y_log);
    let conv: usize = md.cells.iter().map(|c| c.converged).sum();
    let runs: usize = md.cells.iter().map(|c| c.runs).sum();
    let title = format!(
        "Outcome over {} × {}: median final angle per cell ({conv} of {runs} cases converged)",
        md.x_name, md.y_name
    );
    let mut chart = chart(
        area,
        &title,
        &xa,
        &ya,
        &describe(&md.x_name),
        &describe(&md.y_name),
    )?;
    let mut missing = false;
    for c in &md.cells {
        let (x0, x1, y0, y1) = (xe[c.ix], xe[c.ix + 1], ye[c.iy], ye[c.iy + 1]);
        let fill = match c.median_angle {
            Some(a) => rgb(angle_colour(a)),
            None => {
                missing = true;
                RGBColor(170, 170, 170)
            }
        };
        chart
            .draw_series([
                Rectangle::new([(x0, y0), (x1, y1)], fill.filled()),
                Rectangle::new([(x0, y0), (x1, y1)], WHITE.stroke_width(1)),
            ])
            .map_err(err)?;
        if c.converged < c.runs {
            let (ix, iy) = (0.22 * (x1 - x0), 0.22 * (y1 - y0));
            let style = RGBColor(25, 25, 25).stroke_width(2);
            let mut lines = vec![PathElement::new(
                vec![(x0 + ix, y0 + iy), (x1 - ix, y1 - iy)],
                style,
            )];
            if c.converged == 0 {
                lines.push(PathElement::new(
                    vec![(x0 + ix, y1 - iy), (x1 - ix, y0 + iy)],
                    style,
                ));
            }
            chart.draw_series(lines).map_err(err)?;
        }
    }
    let segments = match &md.boundary {
        Some(b) => boundary_segments(md, &xa, &ya, b),
        None => Vec::new(),
    };
    for (w, c) in [(7, WHITE), (3, BLACK)] {
        chart
            .draw_series(
                segments
                    .iter()
                    .map(|s| PathElement::new(s.to_vec(), c.stroke_width(w))),
            )
            .map_err(err)?;
    }
    let partial = md
        .cells
        .iter()
        .any(|c| c.converged > 0 && c.converged < c.runs);
    let none = md.cells.iter().any(|c| c.converged == 0);
    draw_map_side(side, [none, partial, !segments.is_empty(), missing])
}

/// The colour bar and the key of the map's marks (those drawn: no case
/// converged, some did not, the boundary, cells without a final angle).
fn draw_map_side(area: &Area<'_>, shown: [bool; 4]) -> Result<(), String> {
    let [none, partial, boundary, missing] = shown;
    let (_, h) = area.dim_in_pixel();
    let (bar, key) = area.split_vertically((h as f64 * 0.62) as i32);
    let xa = Axis::linear(0.0, 1.0);
    let mut ya = Axis::log(ANGLE_MIN, ANGLE_MAX);
    ya.floor = true;
    ya.ticks = [0.01, 0.1, 1.0, 2.0, 10.0, 100.0]
        .iter()
        .map(|v: &f64| v.log10())
        .collect();
    ya.light = Vec::new();
    let mut chart = ChartBuilder::on(&bar)
        .caption("median final angle", ("sans-serif", 18))
        .margin(10)
        .margin_top(40)
        .margin_left(36)
        .margin_right(90)
        .y_label_area_size(56)
        .x_label_area_size(4)
        .build_cartesian_2d(xa.spec(), ya.spec())
        .map_err(err)?;
    let fy = |v: &f64| format!("{}°", ya.label(*v));
    chart
        .configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_label_formatter(&fy)
        .label_style(("sans-serif", 16))
        .draw()
        .map_err(err)?;
    let n = 120;
    chart
        .draw_series((0..n).map(|k| {
            let t0 = ya.lo + (ya.hi - ya.lo) * k as f64 / n as f64;
            let t1 = ya.lo + (ya.hi - ya.lo) * (k + 1) as f64 / n as f64;
            let c = rgb(angle_colour(10f64.powf(0.5 * (t0 + t1))));
            Rectangle::new([(0.0, t0), (1.0, t1)], c.filled())
        }))
        .map_err(err)?;
    // The key: what the marks mean.
    let font = ("sans-serif", 16)
        .into_font()
        .color(&BLACK)
        .pos(Pos::new(HPos::Left, VPos::Center));
    let mut y = -14;
    let x = 14;
    let dark = RGBColor(25, 25, 25).stroke_width(2);
    let item =
        |y: i32, text: &str| key.draw(&Text::new(text.to_string(), (x + 34, y), font.clone()));
    // A swatch with one diagonal (some runs failed) or both (none converged).
    let swatch = |y: i32, both: bool, text: &str| -> Result<(), String> {
        key.draw(&Rectangle::new(
            [(x, y - 9), (x + 24, y + 9)],
            RGBColor(244, 109, 67).filled(),
        ))
        .map_err(err)?;
        let rising = vec![(x + 5, y + 5), (x + 19, y - 5)];
        let falling = vec![(x + 5, y - 5), (x + 19, y + 5)];
        for line in std::iter::once(falling).filter(|_| both).chain([rising]) {
            key.draw(&PathElement::new(line, dark)).map_err(err)?;
        }
        item(y, text).map_err(err)
    };
    if none {
        y += 28;
        swatch(y, true, "no case converged")?;
    }
    if partial {
        y += 28;
        swatch(y, false, "some did not converge")?;
    }
    if boundary {
        y += 28;
        key.draw(&PathElement::new(
            vec![(x, y), (x + 24, y)],
            BLACK.stroke_width(3),
        ))
        .map_err(err)?;
        item(y, "λ·τc = 1 (Eq. 20)").map_err(err)?;
    }
    if missing {
        y += 28;
        key.draw(&Rectangle::new(
            [(x, y - 9), (x + 24, y + 9)],
            RGBColor(170, 170, 170).filled(),
        ))
        .map_err(err)?;
        item(y, "no final angle").map_err(err)?;
    }
    Ok(())
}

fn draw_map_note(area: &Area<'_>, why: &str) -> Result<(), String> {
    let xa = Axis::linear(0.0, 1.0);
    let mut chart = chart(area, "Map", &xa, &xa, "", "")?;
    note(&mut chart, &xa, &xa, why)
}

/// The legend text of each group.
fn legend_labels(stats: &[GroupStats]) -> Vec<String> {
    stats
        .iter()
        .map(|g| {
            let name = if g.name.is_empty() {
                "(no group)"
            } else {
                &g.name
            };
            let mut s = format!("{name} ({}/{} converged", g.converged, g.cases);
            if g.errors > 0 {
                s.push_str(&format!(", {} could not run", g.errors));
            }
            s.push(')');
            s
        })
        .collect()
}

/// The legend shared by the two top panels: one entry per group, in
/// columns across the figure (its height, pixels, for `width`).
fn legend_layout(root: &Area<'_>, labels: &[String], width: u32) -> (usize, u32, u32) {
    let font = TextStyle::from(("sans-serif", 18).into_font());
    let text_w = labels
        .iter()
        .map(|l| {
            root.estimate_text_size(l, &font)
                .map(|s| s.0)
                .unwrap_or(300)
        })
        .max()
        .unwrap_or(0);
    let col_w = text_w + 70;
    let cols = ((width.saturating_sub(40)) / col_w.max(1)).clamp(1, labels.len().max(1) as u32);
    let rows = labels.len().div_ceil(cols as usize) as u32;
    (cols as usize, col_w, rows * 28 + 12)
}

fn draw_legend(area: &Area<'_>, labels: &[String], cols: usize, col_w: u32) -> Result<(), String> {
    let font = ("sans-serif", 18)
        .into_font()
        .color(&BLACK)
        .pos(Pos::new(HPos::Left, VPos::Center));
    for (i, l) in labels.iter().enumerate() {
        let (c, r) = ((i % cols) as i32, (i / cols) as i32);
        let (x, y) = (30 + c * col_w as i32, 16 + r * 28);
        let colour = rgb(group_colour(i));
        let style = colour.stroke_width(3);
        if dashed(i) {
            area.draw(&PathElement::new(vec![(x, y), (x + 11, y)], style))
                .map_err(err)?;
            area.draw(&PathElement::new(vec![(x + 19, y), (x + 30, y)], style))
                .map_err(err)?;
        } else {
            area.draw(&PathElement::new(vec![(x, y), (x + 30, y)], style))
                .map_err(err)?;
        }
        draw_marker(area, i, (x + 15, y), colour)?;
        area.draw(&Text::new(l.clone(), (x + 42, y), font.clone()))
            .map_err(err)?;
    }
    Ok(())
}

/// The report of a sweep (see the module doc) as PNG bytes, [`WIDTH`] ×
/// [`HEIGHT`]: the success rate and the final-angle CDF side by side, and
/// the map below them when `meta.report.map` is set. Empty or all-failed
/// results draw empty panels with a note; `Err` only when drawing or
/// encoding fails.
pub fn draw_report(meta: &ResultsMeta, rows: &[Row]) -> Result<Vec<u8>, String> {
    register_font()?;
    let (w, h) = (WIDTH, HEIGHT);
    let stats = group_stats(rows);
    let curves = success_curves(meta, rows);
    let angles = final_angles(rows);
    let map = meta.report.map.as_ref().map(|_| map_data(meta, rows));
    let converged: usize = stats.iter().map(|g| g.converged).sum();
    let errors: usize = stats.iter().map(|g| g.errors).sum();
    let mut title = format!(
        "{} — {} cases, {} converged",
        if meta.sweep.is_empty() {
            "sweep"
        } else {
            &meta.sweep
        },
        rows.len(),
        converged
    );
    if !rows.is_empty() {
        title.push_str(&format!(
            " ({}%)",
            short_float(100.0 * converged as f64 / rows.len() as f64)
        ));
    }
    if errors > 0 {
        title.push_str(&format!(", {errors} could not run (counted as failures)"));
    }
    if meta.cases != rows.len() as u64 {
        title.push_str(&format!(
            " — {} of the sweep's {} cases",
            rows.len(),
            meta.cases
        ));
    }
    let labels = legend_labels(&stats);
    let mut buf = vec![255u8; w as usize * h as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let (head, rest) = root.split_vertically(74);
        head.draw(&Text::new(
            title,
            (24, 10),
            ("sans-serif", 28).into_font().color(&BLACK),
        ))
        .map_err(err)?;
        if !meta.description.is_empty() {
            head.draw(&Text::new(
                meta.description.clone(),
                (26, 46),
                ("sans-serif", 18).into_font().color(&RGBColor(90, 90, 90)),
            ))
            .map_err(err)?;
        }
        let (cols, col_w, legend_h) = legend_layout(&root, &labels, w);
        let (legend, body) = rest.split_vertically(legend_h);
        draw_legend(&legend, &labels, cols, col_w)?;
        let (_, body_h) = body.dim_in_pixel();
        let (top, bottom) = match map {
            Some(_) => {
                let (t, b) = body.split_vertically((body_h as f64 * 0.46) as i32);
                (t, Some(b))
            }
            None => (body, None),
        };
        let (a, b) = top.split_horizontally((w / 2) as i32);
        draw_success(&a, &curves)?;
        draw_cdf(&b, &angles)?;
        if let (Some(bottom), Some(m)) = (bottom, &map) {
            let (m_area, side) = bottom.split_horizontally((w - 250) as i32);
            match m {
                Ok(md) => draw_map(&m_area, &side, md)?,
                Err(why) => draw_map_note(&m_area, why)?,
            }
        }
        root.present().map_err(err)?;
    }
    encode_png(&buf, w, h)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::study::file::ReportConfig;
    use crate::study::value::{Column, ColumnKind};

    /// A row of group `group` with the given swept values.
    pub(crate) fn row(group: &str, values: Vec<Cell>, converged: bool) -> Row {
        Row {
            case_id: 0,
            group: group.into(),
            sample: 0,
            repeat: 0,
            values,
            law: "foe".into(),
            mode: "discrete".into(),
            world: "kinematic".into(),
            status: if converged {
                "converged".into()
            } else {
                "max_iterations".into()
            },
            converged,
            initial_angle_deg: None,
            final_angle_deg: None,
            iterations: Some(100),
            time_to_2deg_s: None,
            tau_c_s: None,
            degenerate_iterations: Some(0),
            max_twist_error_linear: None,
            max_twist_error_angular: None,
            wall_time_s: 0.01,
            error: None,
        }
    }

    /// Results metadata with these columns and report.
    pub(crate) fn meta(columns: Vec<Column>, x: &str, map: Option<[&str; 2]>) -> ResultsMeta {
        ResultsMeta {
            sweep: "test-sweep".into(),
            description: "synthetic results".into(),
            fingerprint: "00".into(),
            cases: 0,
            columns,
            report: ReportConfig {
                x: Some(x.into()),
                map: map.map(|[a, b]| [a.to_string(), b.to_string()]),
            },
            x: x.into(),
        }
    }

    /// A tiny deterministic generator (xorshift) for synthetic rows.
    pub(crate) struct Rng(u64);
    impl Rng {
        pub(crate) fn new(seed: u64) -> Self {
            Self(seed.max(1))
        }
        /// Uniform in [0, 1).
        pub(crate) fn next(&mut self) -> f64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            (self.0 >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    /// The basin study: 4 groups, initial angles 5–60°, success falling off
    /// with the angle (faster for some groups), one error.
    pub(crate) fn basin_rows() -> (ResultsMeta, Vec<Row>) {
        let groups = [
            ("robot-foe · discrete", 45.0),
            ("robot-foe · continuous", 55.0),
            ("kinematic-vel20 · discrete", 30.0),
            ("kinematic-vel22 · discrete", 20.0),
        ];
        let mut rng = Rng::new(7);
        let mut rows = Vec::new();
        for (g, half) in groups {
            for k in 0..100 {
                let a0 = 5.0 + 55.0 * rng.next();
                let p = 1.0 / (1.0 + ((a0 - half) / 5.0).exp());
                let ok = rng.next() < p;
                let mut r = row(g, vec![], ok);
                r.case_id = rows.len() as u64;
                r.sample = k;
                r.initial_angle_deg = Some(a0);
                r.final_angle_deg = Some(if ok {
                    10f64.powf(-3.0 + 2.5 * rng.next())
                } else {
                    20.0 + 150.0 * rng.next()
                });
                rows.push(r);
            }
        }
        let mut e = row("robot-foe · discrete", vec![], false);
        e.status = "error".into();
        e.error = Some("refused".into());
        rows.push(e);
        let mut m = meta(vec![], "initial_angle_deg", None);
        m.sweep = "basin".into();
        m.description = "basin of attraction: success against the initial misalignment".into();
        m.cases = rows.len() as u64;
        (m, rows)
    }

    /// The λ × Z0 study of Eq. 20: converged iff λ·τc < 1, τc = Z0/8.485.
    pub(crate) fn map_rows() -> (ResultsMeta, Vec<Row>) {
        let lambdas: Vec<f64> = (0..10).map(|i| 0.05 * 10f64.powf(i as f64 / 4.5)).collect();
        let z0s = [2.0, 3.0, 4.0, 6.0, 8.0, 10.0, 14.0, 20.0];
        let mut rng = Rng::new(3);
        let mut rows = Vec::new();
        for &l in &lambdas {
            for &z in &z0s {
                let tau = z / 8.485;
                let ok = l * tau < 1.0;
                let mut r = row(
                    "kinematic · vel20 · discrete",
                    vec![Cell::Float(l), Cell::Float(z)],
                    ok,
                );
                r.case_id = rows.len() as u64;
                r.tau_c_s = Some(tau);
                r.initial_angle_deg = Some(20.0);
                r.final_angle_deg = Some(if ok {
                    1e-6 * (1.0 + rng.next())
                } else {
                    30.0 + 140.0 * rng.next()
                });
                if !ok {
                    r.status = "diverged".into();
                }
                rows.push(r);
            }
        }
        let cols = vec![
            Column::new("law.lambda", ColumnKind::Float),
            Column::new("scene.z0", ColumnKind::Float),
        ];
        let mut m = meta(cols, "law.lambda", Some(["law.lambda", "scene.z0"]));
        m.sweep = "eq20-stability".into();
        m.description = "Eq. 20 stability: gain λ against depth Z0 (kinematic world)".into();
        m.cases = rows.len() as u64;
        (m, rows)
    }

    /// Ten groups with long names over a λ × Z0 map with two repeats per
    /// cell whose outcome is noisy near the boundary.
    pub(crate) fn many_rows() -> (ResultsMeta, Vec<Row>) {
        let (mut m, base) = map_rows();
        let mut rng = Rng::new(11);
        let mut rows = Vec::new();
        for g in 0..10 {
            for r in &base {
                for rep in 0..2 {
                    let mut r = r.clone();
                    let l = r.values[0].as_f64().unwrap();
                    let z = r.values[1].as_f64().unwrap();
                    let margin = 0.6 + 0.08 * g as f64;
                    let ok = l * z / 8.485 < margin * (0.8 + 0.4 * rng.next());
                    r.group = format!("world-{g} · law-{} · discrete", ["foe", "vel20"][g % 2]);
                    r.repeat = rep;
                    r.converged = ok;
                    r.status = if ok { "converged" } else { "diverged" }.into();
                    r.initial_angle_deg = Some(5.0 + 55.0 * rng.next());
                    r.final_angle_deg = Some(if ok {
                        10f64.powf(-3.0 + 3.0 * rng.next())
                    } else {
                        3.0 + 160.0 * rng.next()
                    });
                    rows.push(r);
                }
            }
        }
        m.sweep = "many-groups".into();
        m.cases = rows.len() as u64;
        m.x = "initial_angle_deg".into();
        (m, rows)
    }

    /// Decodes a PNG: (width, height, RGB pixels).
    pub(crate) fn decode(png: &[u8]) -> (u32, u32, Vec<[u8; 3]>) {
        let dec = png::Decoder::new(std::io::Cursor::new(png.to_vec()));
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

    fn count(px: &[[u8; 3]], c: [u8; 3], tol: i32) -> usize {
        px.iter()
            .filter(|p| (0..3).all(|k| (p[k] as i32 - c[k] as i32).abs() <= tol))
            .count()
    }

    #[test]
    fn initial_angles_are_binned_and_distinct_values_are_not() {
        let (m, rows) = basin_rows();
        let sc = success_curves(&m, &rows);
        let XKind::Bins { lo, width, count } = sc.kind else {
            panic!("{:?}", sc.kind)
        };
        assert_eq!(count, 10);
        assert!(
            (5.0..6.0).contains(&lo) && (5.0..6.0).contains(&width),
            "{lo} {width}"
        );
        assert_eq!(sc.xs.len(), 10);
        assert_eq!(sc.curves.len(), 4);
        // The error row has no initial angle.
        assert_eq!(sc.without_x, 1);
        let n: usize = sc.curves.iter().flat_map(|c| &c.1).map(|p| p.n).sum();
        assert_eq!(n, 400);
        // Success falls off with the angle.
        let first = &sc.curves[0].1;
        assert!(
            first[0].percent > 90.0 && first[9].percent < 30.0,
            "{first:?}"
        );

        let (m, rows) = map_rows();
        let sc = success_curves(&m, &rows);
        assert_eq!(sc.kind, XKind::Distinct { log: true });
        assert_eq!(sc.xs.len(), 10);
        // λ = 0.05 converges at every depth.
        assert_eq!(sc.curves[0].1[0].percent, 100.0);
        assert_eq!(sc.curves[0].1[0].n, 8);
    }

    #[test]
    fn text_columns_are_categories_and_errors_are_failures() {
        let cols = vec![Column::new("law", ColumnKind::Str)];
        let m = meta(cols, "law", None);
        let mut rows = vec![
            row("g", vec![Cell::Str("foe".into())], true),
            row("g", vec![Cell::Str("foe".into())], false),
            row("g", vec![Cell::Str("vel20".into())], true),
        ];
        let mut e = row("g", vec![Cell::Str("vel20".into())], true);
        e.status = "error".into();
        rows.push(e);
        let sc = success_curves(&m, &rows);
        assert_eq!(
            sc.kind,
            XKind::Categories(vec!["foe".into(), "vel20".into()])
        );
        let p = &sc.curves[0].1;
        assert_eq!((p[0].percent, p[1].percent), (50.0, 50.0));
        assert_eq!(group_stats(&rows)[0].errors, 1);
    }

    #[test]
    fn the_map_boundary_is_lambda_tau_one() {
        let (m, rows) = map_rows();
        let md = map_data(&m, &rows).unwrap();
        // λ spans 100×; Z0 (2 … 20) is spaced evenly in log.
        assert!(md.x_log && md.y_log);
        assert!(!log_spaced(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]));
        assert!(!log_spaced(&[1.0, 10.0]) && log_spaced(&[1.0, 30.0]));
        assert_eq!((md.xs.len(), md.ys.len(), md.cells.len()), (10, 8, 80));
        let b = md.boundary.as_ref().unwrap();
        assert_eq!(b.len(), 8);
        for &(l, z) in b {
            assert!((l - 8.485 / z).abs() < 1e-9, "{l} {z}");
        }
        // The boundary separates converged from non-converged cells.
        for c in &md.cells {
            let (l, z) = (md.xs[c.ix], md.ys[c.iy]);
            assert_eq!(c.converged == 1, l < 8.485 / z, "{l} {z}");
            let a = c.median_angle.unwrap();
            assert_eq!(a < WITHIN_DEG, c.converged == 1);
        }
        let mut m2 = m.clone();
        m2.report.map = Some(["law.lambda".into(), "nope".into()]);
        assert!(map_data(&m2, &rows).unwrap_err().contains("nope"));
    }

    #[test]
    fn boundary_segments_stay_in_the_chart() {
        let (m, rows) = map_rows();
        let md = map_data(&m, &rows).unwrap();
        let (xa, _) = map_axis(&md.xs, md.x_log);
        let (ya, _) = map_axis(&md.ys, md.y_log);
        let segs = boundary_segments(&md, &xa, &ya, md.boundary.as_ref().unwrap());
        assert!(!segs.is_empty());
        for s in &segs {
            for p in s {
                assert!(p.0 >= xa.lo - 1e-9 && p.0 <= xa.hi + 1e-9);
                assert!(p.1 >= ya.lo - 1e-9 && p.1 <= ya.hi + 1e-9);
            }
        }
        // The curve reaches the top and bottom edges of the Z0 axis.
        let ys: Vec<f64> = segs.iter().flat_map(|s| s.iter().map(|p| p.1)).collect();
        let (lo, hi) = min_max(&ys);
        assert!(
            (lo - ya.lo).abs() < 1e-6 && (hi - ya.hi).abs() < 1e-6,
            "{lo} {hi}"
        );
    }

    #[test]
    fn log_axes_tick_at_decades_and_colours_split_at_two_degrees() {
        let a = Axis::log(0.01, 180.0);
        let labels: Vec<String> = a.ticks.iter().map(|t| a.label(*t)).collect();
        assert_eq!(labels, ["0.01", "0.1", "1", "10", "100"]);
        let b = Axis::log(2.0, 30.0);
        let labels: Vec<String> = b.ticks.iter().map(|t| b.label(*t)).collect();
        assert_eq!(labels, ["2", "5", "10", "20"]);
        let l = Axis::linear(-4.0, 104.0);
        let labels: Vec<String> = l.ticks.iter().map(|t| l.label(*t)).collect();
        assert_eq!(labels, ["0", "20", "40", "60", "80", "100"]);
        let g = angle_colour(0.01);
        let r = angle_colour(170.0);
        assert!(g[1] > g[0] && r[0] > r[1], "{g:?} {r:?}");
        let at2 = angle_colour(2.0);
        assert_eq!(at2, [255, 255, 191]);
    }

    #[test]
    fn the_report_is_a_png_with_every_group_drawn() {
        let (m, rows) = basin_rows();
        let png = draw_report(&m, &rows).unwrap();
        let (w, h, px) = decode(&png);
        assert_eq!((w, h), (WIDTH, HEIGHT));
        let white = count(&px, [255, 255, 255], 0);
        assert!(white < px.len() * 97 / 100, "nearly blank: {white}");
        for i in 0..4 {
            let n = count(&px, group_colour(i), 0);
            assert!(n > 400, "group {i}: {n} pixels of its colour");
        }
        // No map: no cell colours.
        assert!(count(&px, angle_colour(0.01), 3) < 50);
        // Dark text in the title strip.
        let title_dark = px[..(WIDTH * 60) as usize]
            .iter()
            .filter(|p| p[0] < 60 && p[1] < 60 && p[2] < 60)
            .count();
        assert!(title_dark > 300, "{title_dark}");
    }

    #[test]
    fn the_map_report_has_green_and_red_cells_below_the_curves() {
        let (m, rows) = map_rows();
        let png = draw_report(&m, &rows).unwrap();
        let (w, h, px) = decode(&png);
        assert_eq!((w, h), (WIDTH, HEIGHT));
        // Converged cells (≈1e-6°: the darkest green) and diverged ones
        // (30–170°: orange to dark red) fill large areas of the lower half.
        let lower = &px[px.len() / 2..];
        let green = count(lower, angle_colour(0.01), 2);
        let red = lower
            .iter()
            .filter(|p| p[0] > 150 && p[1] < 120 && p[2] < 90)
            .count();
        assert!(green > 20_000, "{green} green pixels");
        assert!(red > 20_000, "{red} red pixels");
    }

    #[test]
    fn empty_and_degenerate_results_still_draw() {
        let (m, _) = basin_rows();
        for rows in [vec![], {
            let mut e = row("only", vec![], false);
            e.status = "error".into();
            vec![e]
        }] {
            let png = draw_report(&m, &rows).unwrap();
            assert_eq!(decode(&png).0, WIDTH);
        }
        // A map over a missing column, one group, one value.
        let (mut m, mut rows) = map_rows();
        rows.truncate(1);
        let png = draw_report(&m, &rows).unwrap();
        assert_eq!(decode(&png).1, HEIGHT);
        m.report.map = Some(["law.lambda".into(), "nope".into()]);
        m.x = "nope".into();
        let png = draw_report(&m, &rows).unwrap();
        assert_eq!(decode(&png).1, HEIGHT);
    }

    /// Writes the sample figures for a look:
    /// `cargo test --lib study::figure::tests::sample_figures -- --ignored`.
    #[test]
    #[ignore = "writes /tmp/report-{basin,map,many}.png"]
    fn sample_figures() {
        let (m, rows) = basin_rows();
        std::fs::write("/tmp/report-basin.png", draw_report(&m, &rows).unwrap()).unwrap();
        let (m, rows) = map_rows();
        std::fs::write("/tmp/report-map.png", draw_report(&m, &rows).unwrap()).unwrap();
        let (m, rows) = many_rows();
        std::fs::write("/tmp/report-many.png", draw_report(&m, &rows).unwrap()).unwrap();
    }
}
