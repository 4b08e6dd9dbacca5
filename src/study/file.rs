//! The sweep file: a base scenario, fixed overrides, grid axes, random axes,
//! repeats and one seed (TOML, `deny_unknown_fields`, located errors like
//! scenario files; `docs/STUDIES.md` documents every field).

use crate::error::FieldError;
use crate::scenario::InputError;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::PathBuf;

/// A whole sweep file, as read from TOML.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SweepFile {
    /// `[sweep]`: name, base scenario, seed, samples, repeats, fixed overrides.
    pub sweep: SweepMeta,
    /// `[[grid]]`: every combination of their values is a cell.
    #[serde(default)]
    pub grid: Vec<GridAxis>,
    /// `[[random]]`: drawn once per sample, the same draws in every cell.
    #[serde(default)]
    pub random: Vec<RandomAxis>,
    /// `[report]`: what the plots show.
    #[serde(default)]
    pub report: ReportConfig,
}

/// The `[sweep]` section.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SweepMeta {
    /// Name of the study (file names, titles).
    pub name: String,
    /// One line on what the study asks.
    #[serde(default)]
    pub description: String,
    /// Base scenario: a built-in name or a path relative to the sweep file.
    pub base: String,
    /// Seed of every random axis (default 1).
    #[serde(default = "one")]
    pub seed: u64,
    /// Draws of the random axes per cell (default 1; with no random axis it
    /// must be 1).
    #[serde(default = "one_u32")]
    pub samples: u32,
    /// Runs of every (cell, sample) with distinct scene seeds
    /// `scene.seed + r`, `r = 0 … repeats − 1` (default 1).
    #[serde(default = "one_u32")]
    pub repeats: u32,
    /// Overrides applied to the base before the axes, by dotted path.
    #[serde(default)]
    pub set: BTreeMap<String, toml::Value>,
}

fn one() -> u64 {
    1
}

fn one_u32() -> u32 {
    1
}

/// A grid axis: one field (or several moved together) and its values.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct GridAxis {
    /// The dotted path of the scenario field (`law.lambda`), or `scenario`
    /// for the base scenario itself.
    #[serde(default)]
    pub field: Option<String>,
    /// Several fields that take their values together: each entry of
    /// `values` is then an array with one value per field.
    #[serde(default)]
    pub fields: Option<Vec<String>>,
    /// The values, in order.
    #[serde(default)]
    pub values: Option<Vec<toml::Value>>,
    /// A range instead of a list (numeric fields only).
    #[serde(default)]
    pub range: Option<Range>,
    /// Names of the values in group labels and legends (one per value;
    /// default: the values themselves).
    #[serde(default)]
    pub labels: Option<Vec<String>>,
}

/// A linear or logarithmic range of `steps` values, ends included.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Range {
    /// First value.
    pub from: f64,
    /// Last value.
    pub to: f64,
    /// Number of values (≥ 2, or 1 for `from` alone).
    pub steps: u32,
    /// `linear` (default) or `log`.
    #[serde(default)]
    pub scale: Scale,
}

/// Spacing of a range.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Scale {
    /// Equal differences.
    #[default]
    Linear,
    /// Equal ratios (both ends > 0).
    Log,
}

impl Range {
    /// The values of the range.
    pub fn values(&self) -> Vec<f64> {
        let n = self.steps.max(1) as usize;
        (0..n)
            .map(|i| {
                let t = if n == 1 {
                    0.0
                } else {
                    i as f64 / (n - 1) as f64
                };
                let v = match self.scale {
                    Scale::Linear => self.from + (self.to - self.from) * t,
                    Scale::Log => (self.from.ln() + (self.to.ln() - self.from.ln()) * t).exp(),
                };
                // The ends exactly as written.
                if i == 0 {
                    self.from
                } else if i == n - 1 {
                    self.to
                } else {
                    v
                }
            })
            .collect()
    }

    fn validate(&self) -> Result<(), FieldError> {
        for (k, v) in [("from", self.from), ("to", self.to)] {
            crate::error::finite(k, v)?;
        }
        if self.steps == 0 || self.steps > MAX_CELLS as u32 {
            return Err(FieldError::new(
                "steps",
                format!("must be 1 … {MAX_CELLS} (got {})", self.steps),
            ));
        }
        if self.scale == Scale::Log && (self.from <= 0.0 || self.to <= 0.0) {
            return Err(FieldError::new(
                "from",
                "a log range needs from > 0 and to > 0",
            ));
        }
        Ok(())
    }
}

/// A random axis: one field and the distribution it is drawn from.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RandomAxis {
    /// The dotted path of the scenario field.
    pub field: String,
    /// Uniform in `[lo, hi)` (a number field).
    #[serde(default)]
    pub uniform: Option<[f64; 2]>,
    /// Initial misalignment: a total angle uniform in `[lo, hi)` degrees
    /// with a direction uniform in [0°, 360°), for `robot_loop.offset_deg`
    /// (turned into pan and tilt) or `kinematic.t0` (the base's speed kept).
    #[serde(default)]
    pub misalignment_deg: Option<[f64; 2]>,
}

/// The `[report]` section: what `report.png` and the comparison recording show.
#[derive(Debug, Clone, PartialEq, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReportConfig {
    /// Column on the x axis of the success-rate panel (default:
    /// `initial_angle_deg` when there are random axes, else the first
    /// numeric grid field).
    pub x: Option<String>,
    /// Two numeric grid fields drawn as a map of the outcome (x, then y).
    /// When one of them is `law.lambda`, the map also draws `λ τc = 1`.
    pub map: Option<[String; 2]>,
}

/// The kind of a random axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Distribution {
    /// Uniform in a range.
    Uniform(f64, f64),
    /// A misalignment angle range, degrees.
    Misalignment(f64, f64),
}

impl RandomAxis {
    /// The axis's distribution (checked by [`SweepFile::validate`]).
    pub fn distribution(&self) -> Distribution {
        match (self.uniform, self.misalignment_deg) {
            (Some([a, b]), _) => Distribution::Uniform(a, b),
            (None, Some([a, b])) => Distribution::Misalignment(a, b),
            (None, None) => Distribution::Uniform(0.0, 0.0),
        }
    }
}

/// The most grid cells a sweep may have (the cells are held in memory; a
/// sweep of more runs uses `samples` and `repeats`, which are not).
pub const MAX_CELLS: u64 = 1_000_000;

/// The most cases a sweep may have (ten million: six days of robot runs at
/// 20 runs/s on one machine; the case list of a shard is held in memory).
pub const MAX_CASES: u64 = 10_000_000;

/// The fields a misalignment axis can drive.
pub const MISALIGNMENT_FIELDS: [&str; 2] = ["robot_loop.offset_deg", "kinematic.t0"];

impl SweepFile {
    /// The report's x column: `[report] x`, else `initial_angle_deg` when
    /// there are random axes, else the first numeric grid field, else
    /// `initial_angle_deg`.
    pub fn report_x(&self) -> String {
        if let Some(x) = &self.report.x {
            return x.clone();
        }
        if !self.random.is_empty() {
            return "initial_angle_deg".into();
        }
        self.grid
            .iter()
            .filter(|g| g.range.is_some() || g.fields.is_none())
            .find(|g| {
                g.range.is_some()
                    || g.values.as_ref().is_some_and(|v| {
                        v.iter()
                            .all(|x| matches!(x, toml::Value::Integer(_) | toml::Value::Float(_)))
                    })
            })
            .and_then(|g| g.field.clone())
            .unwrap_or_else(|| "initial_angle_deg".into())
    }

    /// Checks the file's own rules (the axes against the base scenario are
    /// checked by [`crate::study::Plan::new`]). Field paths are relative to
    /// the file (`grid[1].range.steps`).
    pub fn validate(&self) -> Result<(), FieldError> {
        let s = &self.sweep;
        if s.name.trim().is_empty() {
            return Err(FieldError::new("sweep.name", "must not be empty"));
        }
        if s.samples == 0 {
            return Err(FieldError::new("sweep.samples", "must be ≥ 1"));
        }
        if s.repeats == 0 {
            return Err(FieldError::new("sweep.repeats", "must be ≥ 1"));
        }
        if self.random.is_empty() && s.samples != 1 {
            return Err(FieldError::new(
                "sweep.samples",
                "must be 1 without a [[random]] axis",
            ));
        }
        let mut seen: Vec<&str> = Vec::new();
        for (i, g) in self.grid.iter().enumerate() {
            let at = |f: &str, m: String| FieldError::new(format!("grid[{i}].{f}"), m);
            let names = g.field_names();
            match (&g.field, &g.fields) {
                (Some(_), Some(_)) => {
                    return Err(at("fields", "give `field` or `fields`, not both".into()))
                }
                (None, None) => return Err(at("field", "a grid axis needs `field`".into())),
                (None, Some(f)) if f.is_empty() => {
                    return Err(at("fields", "must name at least one field".into()))
                }
                _ => {}
            }
            match (&g.values, &g.range) {
                (Some(_), Some(_)) => {
                    return Err(at("range", "give `values` or `range`, not both".into()))
                }
                (None, None) => return Err(at("values", "a grid axis needs `values`".into())),
                (Some(v), None) if v.is_empty() => {
                    return Err(at("values", "must hold at least one value".into()))
                }
                (None, Some(r)) => {
                    if names.len() != 1 {
                        return Err(at("range", "a range drives one `field`".into()));
                    }
                    r.validate()
                        .map_err(|e| e.in_section(&format!("grid[{i}].range")))?;
                }
                _ => {}
            }
            if let (Some(_), Some(vals)) = (&g.fields, &g.values) {
                for (j, v) in vals.iter().enumerate() {
                    let ok = v.as_array().is_some_and(|a| a.len() == names.len());
                    if !ok {
                        return Err(at(
                            &format!("values[{j}]"),
                            format!("must be an array of {} values, one per field", names.len()),
                        ));
                    }
                }
            }
            if let Some(l) = &g.labels {
                let n = g.tuples().len();
                if l.len() != n {
                    return Err(at(
                        "labels",
                        format!("needs one label per value ({n}, got {})", l.len()),
                    ));
                }
            }
            for n in names {
                if seen.contains(&n) {
                    return Err(at("field", format!("`{n}` is swept twice")));
                }
                seen.push(n);
            }
        }
        let mut cells: u64 = 1;
        for (i, g) in self.grid.iter().enumerate() {
            let n = match (&g.values, &g.range) {
                (Some(v), _) => v.len() as u64,
                (None, Some(r)) => r.steps as u64,
                (None, None) => 1,
            };
            cells = cells.saturating_mul(n);
            if cells > MAX_CELLS {
                return Err(FieldError::new(
                    format!("grid[{i}]"),
                    format!("the grid has more than {MAX_CELLS} cells"),
                ));
            }
        }
        let cases = cells
            .saturating_mul(s.samples as u64)
            .saturating_mul(s.repeats as u64);
        if cases > MAX_CASES {
            return Err(FieldError::new(
                "sweep.samples",
                format!("the sweep has more than {MAX_CASES} cases"),
            ));
        }
        for (i, r) in self.random.iter().enumerate() {
            let at = |f: &str, m: String| FieldError::new(format!("random[{i}].{f}"), m);
            let range = match (r.uniform, r.misalignment_deg) {
                (Some(_), Some(_)) => {
                    return Err(at(
                        "misalignment_deg",
                        "give `uniform` or `misalignment_deg`, not both".into(),
                    ))
                }
                (None, None) => {
                    return Err(at(
                        "field",
                        "a random axis needs `uniform` or `misalignment_deg`".into(),
                    ))
                }
                (Some(u), None) => ("uniform", u),
                (None, Some(m)) => {
                    if !MISALIGNMENT_FIELDS.contains(&r.field.as_str()) {
                        return Err(at(
                            "field",
                            format!(
                                "a misalignment drives {} (got `{}`)",
                                MISALIGNMENT_FIELDS.join(" or "),
                                r.field
                            ),
                        ));
                    }
                    if !(0.0..90.0).contains(&m[0]) || !(0.0..90.0).contains(&m[1]) {
                        return Err(at("misalignment_deg", "angles must be in [0°, 90°)".into()));
                    }
                    ("misalignment_deg", m)
                }
            };
            let (k, [lo, hi]) = range;
            if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
                return Err(at(k, format!("needs finite lo ≤ hi (got [{lo}, {hi}])")));
            }
            if seen.contains(&r.field.as_str()) {
                return Err(at("field", format!("`{}` is swept twice", r.field)));
            }
            seen.push(&r.field);
        }
        if s.repeats > 1 && seen.contains(&"scene.seed") {
            return Err(FieldError::new(
                "sweep.repeats",
                "repeats set `scene.seed`; it cannot also be swept",
            ));
        }
        if seen.contains(&"scenario") && s.set.contains_key("scenario") {
            return Err(FieldError::new("sweep.set.scenario", "use `base`"));
        }
        Ok(())
    }
}

impl GridAxis {
    /// The fields this axis drives, in order.
    pub fn field_names(&self) -> Vec<&str> {
        match (&self.field, &self.fields) {
            (Some(f), _) => vec![f.as_str()],
            (None, Some(fs)) => fs.iter().map(String::as_str).collect(),
            (None, None) => Vec::new(),
        }
    }

    /// The axis's values: one tuple (one value per field) per step.
    pub fn tuples(&self) -> Vec<Vec<toml::Value>> {
        match (&self.values, &self.range) {
            (Some(vals), _) => vals
                .iter()
                .map(|v| match (&self.fields, v) {
                    (Some(_), toml::Value::Array(a)) => a.clone(),
                    _ => vec![v.clone()],
                })
                .collect(),
            (None, Some(r)) => r
                .values()
                .into_iter()
                .map(|v| vec![toml::Value::Float(v)])
                .collect(),
            (None, None) => Vec::new(),
        }
    }
}

/// A sweep file together with where it came from.
#[derive(Debug, Clone)]
pub struct LoadedSweep {
    /// The parsed, self-consistent file.
    pub file: SweepFile,
    /// Where it came from (a path, or `builtin:NAME`).
    pub source: String,
    /// The directory relative base paths are resolved from.
    pub base_dir: PathBuf,
    /// The original text.
    pub text: String,
}

impl LoadedSweep {
    /// A located error at a field of the file.
    pub fn error_at(&self, e: &FieldError) -> InputError {
        InputError::from_field(&self.source, &self.text, e)
    }
}

/// Parses sweep text; `source` names it in errors.
pub fn parse_sweep(text: &str, source: &str) -> Result<SweepFile, InputError> {
    let f: SweepFile = toml::from_str(text).map_err(|e| InputError::from_toml(source, text, &e))?;
    f.validate()
        .map_err(|e| InputError::from_field(source, text, &e))?;
    Ok(f)
}

/// Whether TOML text is a sweep file (it has a `[sweep]` table).
pub fn is_sweep_text(text: &str) -> bool {
    toml::from_str::<toml::Table>(text).is_ok_and(|t| t.contains_key("sweep"))
}

/// Loads a sweep by built-in name or by path.
pub fn load_sweep(name_or_path: &str) -> Result<LoadedSweep, InputError> {
    let n = crate::scenario::read_named(
        name_or_path,
        super::builtin::get,
        &super::builtin::names(),
        "sweep",
        "dynservo sweep --list",
    )?;
    let file = parse_sweep(&n.text, &n.source)?;
    Ok(LoadedSweep {
        file,
        source: n.source,
        base_dir: n.base_dir,
        text: n.text,
    })
}
