//! The case list of a sweep: a pure function of the sweep file (and the base
//! scenarios it names).
//!
//! Cases are numbered `index = (cell · samples + sample) · repeats + repeat`,
//! cells being the grid's combinations in row-major order (the first axis
//! varies slowest). The random axes of sample `s` are drawn from the stream
//! `(seed, s)` of [`SplitMix64`]: every cell sees the same draws (common
//! random numbers, so that laws are compared on the same starts), and a
//! case's values do not depend on which cases run before it, on which
//! machine or on which shard. Shard `K/N` takes the cases with
//! `index mod N = K − 1`.

use super::file::{Distribution, LoadedSweep, SweepFile};
use super::value::{Cell, Column, ColumnKind};
use crate::error::FieldError;
use crate::scenario::{self, InputError, LoadedScenario, Scenario};
use crate::scene::rng::SplitMix64;
use std::collections::BTreeMap;
use std::path::PathBuf;

/// A base scenario as the plan holds it.
#[derive(Debug, Clone)]
struct Base {
    /// The TOML tree the axes are written into.
    table: toml::Table,
    source: String,
    base_dir: PathBuf,
}

/// One case of a sweep: where it sits and the values it was given.
#[derive(Debug, Clone, PartialEq)]
pub struct CaseSpec {
    /// Case id: its index in the full case list.
    pub index: u64,
    /// Grid cell (combination of grid values).
    pub cell: usize,
    /// Draw of the random axes.
    pub sample: u32,
    /// Repeat (scene seed offset).
    pub repeat: u32,
    /// One value per [`Plan::columns`] entry.
    pub values: Vec<Cell>,
}

/// The expanded sweep: columns, cells and the rules that make each case.
#[derive(Debug, Clone)]
pub struct Plan {
    sweep: LoadedSweep,
    bases: BTreeMap<String, Base>,
    /// The grid axes: their fields and their value tuples. Cells are not
    /// stored: a cell's values come from its index (mixed radix, the last
    /// axis varying fastest).
    axes: Vec<(Vec<String>, Vec<Vec<toml::Value>>)>,
    /// Number of grid cells (the product of the axes' lengths).
    n_cells: usize,
    /// Per grid axis: its label for each value, when it is in groups.
    group_axes: Vec<Option<Vec<String>>>,
    columns: Vec<Column>,
    /// Index of the first random-axis column.
    first_random: usize,
    fingerprint: u64,
}

/// FNV-1a, 64 bit: a hash that is the same on every machine.
pub fn fnv1a(parts: &[&[u8]]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for p in parts {
        for b in p.iter().chain(std::iter::once(&0xffu8)) {
            h ^= *b as u64;
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    }
    h
}

/// Writes `value` at a dotted path (`a.b`, `a.b[1]`) of a TOML table,
/// creating missing tables.
pub fn set_path(table: &mut toml::Table, path: &str, value: toml::Value) -> Result<(), String> {
    let segs: Vec<&str> = path.split('.').collect();
    let mut t = table;
    for (i, seg) in segs.iter().enumerate() {
        let (key, index) = match seg.find('[') {
            Some(p) => {
                let idx = seg[p + 1..]
                    .strip_suffix(']')
                    .and_then(|s| s.parse::<usize>().ok())
                    .ok_or_else(|| format!("bad index in `{path}`"))?;
                (&seg[..p], Some(idx))
            }
            None => (*seg, None),
        };
        if key.is_empty() {
            return Err(format!("empty key in `{path}`"));
        }
        let last = i + 1 == segs.len();
        if last {
            match index {
                None => {
                    t.insert(key.to_string(), value);
                }
                Some(k) => {
                    let arr = t
                        .get_mut(key)
                        .and_then(|v| v.as_array_mut())
                        .ok_or_else(|| format!("`{key}` is not an array in the base scenario"))?;
                    let slot = arr
                        .get_mut(k)
                        .ok_or_else(|| format!("`{key}` has no element {k}"))?;
                    *slot = value;
                }
            }
            return Ok(());
        }
        if index.is_some() {
            return Err(format!("only the last part of `{path}` may be indexed"));
        }
        let entry = t
            .entry(key.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        t = entry
            .as_table_mut()
            .ok_or_else(|| format!("`{key}` is not a table"))?;
    }
    Ok(())
}

/// The kind of a column from the values it takes.
fn kind_of(values: &[&toml::Value]) -> ColumnKind {
    use toml::Value as V;
    if values.iter().all(|v| matches!(v, V::Integer(_))) {
        ColumnKind::Int
    } else if values
        .iter()
        .all(|v| matches!(v, V::Integer(_) | V::Float(_)))
    {
        ColumnKind::Float
    } else if values.iter().all(|v| matches!(v, V::Boolean(_))) {
        ColumnKind::Bool
    } else {
        ColumnKind::Str
    }
}

fn cell_of(kind: ColumnKind, v: &toml::Value) -> Cell {
    use toml::Value as V;
    match (kind, v) {
        (ColumnKind::Int, V::Integer(i)) => Cell::Int(*i),
        (ColumnKind::Float, V::Integer(i)) => Cell::Float(*i as f64),
        (ColumnKind::Float, V::Float(f)) => Cell::Float(*f),
        (ColumnKind::Bool, V::Boolean(b)) => Cell::Bool(*b),
        (_, V::String(s)) => Cell::Str(s.clone()),
        (_, other) => Cell::Str(other.to_string()),
    }
}

/// Pan and tilt (degrees, as in `robot_loop.offset_deg`) of a direction
/// `angle` off the optical axis at azimuth `azimuth` (radians): the
/// direction `R_y(pan) R_x(tilt) z` of [`crate::world::RobotLoopConfig`].
pub fn misalignment_pan_tilt(angle: f64, azimuth: f64) -> [f64; 2] {
    let d = [
        angle.sin() * azimuth.cos(),
        angle.sin() * azimuth.sin(),
        angle.cos(),
    ];
    let tilt = -d[1].clamp(-1.0, 1.0).asin();
    let pan = d[0].atan2(d[2]);
    [pan.to_degrees(), tilt.to_degrees()]
}

impl Plan {
    /// Expands a sweep: loads its base scenarios and checks that every grid
    /// value and `set` entry can be written into them (unknown fields and
    /// wrong types are located in the sweep file). Whether a combination
    /// passes the scenario's own checks is a case outcome, not an error here.
    pub fn new(sweep: LoadedSweep) -> Result<Self, InputError> {
        let f = &sweep.file;
        let at = |path: String, m: String| sweep.error_at(&FieldError::new(path, m));
        let mut bases = BTreeMap::new();
        let mut load_base = |name: &str, path: String| -> Result<(), InputError> {
            if bases.contains_key(name) {
                return Ok(());
            }
            let resolved = if scenario::builtin::get(name).is_some() {
                name.to_string()
            } else {
                sweep.base_dir.join(name).display().to_string()
            };
            let loaded = scenario::load(&resolved).map_err(|e| at(path, e.to_string()))?;
            let table: toml::Table = toml::from_str(&loaded.scenario.to_toml())
                .map_err(|e| at("sweep.base".into(), e.to_string()))?;
            bases.insert(
                name.to_string(),
                Base {
                    table,
                    source: loaded.source,
                    base_dir: loaded.base_dir,
                },
            );
            Ok(())
        };
        load_base(&f.sweep.base, "sweep.base".into())?;
        // The grid: every axis's tuples, checked against the bases.
        let mut axes: Vec<(Vec<String>, Vec<Vec<toml::Value>>)> = Vec::new();
        for (i, g) in f.grid.iter().enumerate() {
            let names: Vec<String> = g.field_names().iter().map(|s| s.to_string()).collect();
            let tuples = g.tuples();
            if let Some(k) = names.iter().position(|n| n == "scenario") {
                for (j, t) in tuples.iter().enumerate() {
                    let path = value_path(i, j, k, names.len());
                    let name = t[k]
                        .as_str()
                        .ok_or_else(|| at(path.clone(), "a scenario name or path".into()))?;
                    load_base(name, path)?;
                }
            }
            axes.push((names, tuples));
        }
        let n_cells = axes.iter().map(|(_, t)| t.len()).product::<usize>();
        // Columns: grid fields, then random ones.
        let mut columns = Vec::new();
        for (names, tuples) in &axes {
            for (k, n) in names.iter().enumerate() {
                let vals: Vec<&toml::Value> = tuples.iter().map(|t| &t[k]).collect();
                columns.push(Column::new(n, kind_of(&vals)));
            }
        }
        let n_grid_cols = columns.len();
        for r in &f.random {
            match r.distribution() {
                Distribution::Uniform(..) => columns.push(Column::new(&r.field, ColumnKind::Float)),
                Distribution::Misalignment(..) => {
                    columns.push(Column::new("misalignment_deg", ColumnKind::Float));
                    columns.push(Column::new("misalignment_azimuth_deg", ColumnKind::Float));
                    let n = if r.field == "kinematic.t0" { 3 } else { 2 };
                    for k in 0..n {
                        columns.push(Column::new(&format!("{}[{k}]", r.field), ColumnKind::Float));
                    }
                }
            }
        }
        if f.sweep.repeats > 1 {
            columns.push(Column::new("scene.seed", ColumnKind::Int));
        }
        // Group labels: the grid axes that are neither the report's x nor
        // its map, each value by its label or `field=value`.
        let x = f.report_x();
        let map = f.report.map.clone().unwrap_or_default();
        let group_axes = f
            .grid
            .iter()
            .zip(&axes)
            .map(|(g, (names, tuples))| {
                let excluded = names.iter().any(|n| *n == x || map.contains(n));
                (!excluded).then(|| match &g.labels {
                    Some(l) => l.clone(),
                    None => tuples
                        .iter()
                        .map(|t| {
                            names
                                .iter()
                                .zip(t)
                                .map(|(n, v)| label_of(n, v))
                                .collect::<Vec<_>>()
                                .join(" · ")
                        })
                        .collect(),
                })
            })
            .collect();
        let mut parts: Vec<&[u8]> = vec![sweep.text.as_bytes()];
        let texts: Vec<String> = bases.values().map(|b| b.table.to_string()).collect();
        parts.extend(texts.iter().map(|t| t.as_bytes()));
        let fingerprint = fnv1a(&parts);
        let plan = Self {
            sweep,
            bases,
            axes: Vec::new(),
            n_cells,
            group_axes,
            columns,
            first_random: n_grid_cols,
            fingerprint,
        };
        plan.check_values(&axes)?;
        Ok(Self { axes, ..plan })
    }

    /// Each `set` entry and each grid value, written alone into its base,
    /// must give a scenario that deserialises (known fields, right types).
    fn check_values(
        &self,
        axes: &[(Vec<String>, Vec<Vec<toml::Value>>)],
    ) -> Result<(), InputError> {
        let f = &self.sweep.file;
        let at = |path: String, m: String| self.sweep.error_at(&FieldError::new(path, m));
        // Err((true, m)): a path that cannot be written; (false, m): a value
        // the scenario does not take.
        let try_one =
            |base: &str, assignments: &[(&str, &toml::Value)]| -> Result<(), (bool, String)> {
                let mut t = self.bases[base].table.clone();
                for (k, v) in &f.sweep.set {
                    set_path(&mut t, k, v.clone()).map_err(|m| (true, m))?;
                }
                for (k, v) in assignments {
                    set_path(&mut t, k, (*v).clone()).map_err(|m| (true, m))?;
                }
                t.try_into::<Scenario>()
                    .map(|_| ())
                    .map_err(|e| (false, e.message().trim().replace('\n', " ")))
            };
        if let Err((_, m)) = try_one(&f.sweep.base, &[]) {
            return Err(at("sweep.set".into(), m));
        }
        for (i, (names, tuples)) in axes.iter().enumerate() {
            let k_sc = names.iter().position(|n| n == "scenario");
            let g = &f.grid[i];
            // A range's values are all numbers of one type: its first stands
            // for all (a range may have 10^6 steps).
            let n_check = if g.range.is_some() { 1 } else { tuples.len() };
            for (j, t) in tuples.iter().enumerate().take(n_check) {
                let base = k_sc.and_then(|k| t[k].as_str()).unwrap_or(&f.sweep.base);
                let assign: Vec<(&str, &toml::Value)> = names
                    .iter()
                    .zip(t)
                    .filter(|(n, _)| *n != "scenario")
                    .map(|(n, v)| (n.as_str(), v))
                    .collect();
                if let Err((path_err, m)) = try_one(base, &assign) {
                    let at_path = match (path_err, g.fields.is_some(), g.range.is_some()) {
                        (true, true, _) => format!("grid[{i}].fields"),
                        (true, false, _) => format!("grid[{i}].field"),
                        (false, _, true) => format!("grid[{i}].range"),
                        (false, _, false) => value_path(i, j, 0, 1),
                    };
                    return Err(at(at_path, m));
                }
            }
        }
        for (i, r) in f.random.iter().enumerate() {
            if let Distribution::Uniform(lo, _) = r.distribution() {
                let v = toml::Value::Float(lo);
                if let Err((_, m)) = try_one(&f.sweep.base, &[(&r.field, &v)]) {
                    return Err(at(format!("random[{i}].field"), m));
                }
            }
        }
        Ok(())
    }

    /// The index of cell `c`'s value on each grid axis.
    fn cell_steps(&self, mut c: usize) -> Vec<usize> {
        let mut steps = vec![0; self.axes.len()];
        for (k, (_, tuples)) in self.axes.iter().enumerate().rev() {
            steps[k] = c % tuples.len();
            c /= tuples.len();
        }
        steps
    }

    /// Cell `c`'s `(field, value)` assignments, in axis order.
    fn cell(&self, c: usize) -> Vec<(String, toml::Value)> {
        self.axes
            .iter()
            .zip(self.cell_steps(c))
            .flat_map(|((names, tuples), j)| names.iter().cloned().zip(tuples[j].iter().cloned()))
            .collect()
    }

    /// The sweep.
    pub fn sweep(&self) -> &LoadedSweep {
        &self.sweep
    }

    /// The sweep file.
    pub fn file(&self) -> &SweepFile {
        &self.sweep.file
    }

    /// The swept-value columns, in order.
    pub fn columns(&self) -> &[Column] {
        &self.columns
    }

    /// Number of grid cells.
    pub fn cells(&self) -> usize {
        self.n_cells
    }

    /// Number of cases.
    pub fn len(&self) -> u64 {
        let f = &self.sweep.file.sweep;
        self.n_cells as u64 * f.samples as u64 * f.repeats as u64
    }

    /// Whether there is no case (an empty grid axis is refused, so never).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// A hash of the sweep file and its base scenarios: results from
    /// another file are refused by `--resume` and `sweep merge`.
    pub fn fingerprint(&self) -> u64 {
        self.fingerprint
    }

    /// The case indices of shard `k` of `n` (1-based), ascending.
    pub fn shard(&self, k: u32, n: u32) -> impl Iterator<Item = u64> + '_ {
        let (k, n) = (k as u64, n.max(1) as u64);
        (0..self.len()).filter(move |i| i % n == k - 1)
    }

    /// The group label of a case: its grid values outside the report's x
    /// axis and map, e.g. `robot-foe · discrete` or `lambda=0.05`.
    pub fn group(&self, case: &CaseSpec) -> String {
        let parts: Vec<&str> = self
            .group_axes
            .iter()
            .zip(&self.cell_steps(case.cell))
            .filter_map(|(labels, &j)| labels.as_ref().map(|l| l[j].as_str()))
            .collect();
        if parts.is_empty() {
            "all".into()
        } else {
            parts.join(" · ")
        }
    }

    /// Case `index` (< [`Plan::len`]) with its values.
    pub fn case(&self, index: u64) -> CaseSpec {
        self.case_and_scenario(index).0
    }

    /// Case `index` with its values, and the scenario it runs (or why the
    /// combination is refused): one making of the scenario for both.
    pub fn case_and_scenario(&self, index: u64) -> (CaseSpec, Result<LoadedScenario, String>) {
        let f = &self.sweep.file.sweep;
        let (samples, repeats) = (f.samples as u64, f.repeats as u64);
        let repeat = (index % repeats) as u32;
        let sample = ((index / repeats) % samples) as u32;
        let cell = (index / repeats / samples) as usize;
        let mut values = Vec::with_capacity(self.columns.len());
        for (k, (_, v)) in self.cell(cell).iter().enumerate() {
            values.push(cell_of(self.columns[k].kind, v));
        }
        for (r, d) in self.sweep.file.random.iter().zip(self.draws(sample)) {
            match d {
                Draw::Uniform(v) => values.push(Cell::Float(v)),
                Draw::Misalignment { angle, azimuth } => {
                    values.push(Cell::Float(angle.to_degrees()));
                    values.push(Cell::Float(azimuth.to_degrees()));
                    // The components (pan/tilt, or t0) are filled by `build`.
                    let n = if r.field == "kinematic.t0" { 3 } else { 2 };
                    values.extend(std::iter::repeat_n(Cell::Null, n));
                }
            }
        }
        if f.repeats > 1 {
            values.push(Cell::Null);
        }
        let mut case = CaseSpec {
            index,
            cell,
            sample,
            repeat,
            values,
        };
        // The derived columns (pan/tilt, t0, scene seed) come from the
        // scenario the case runs; a case whose scenario cannot be made
        // leaves them null.
        let scenario = self.build(&mut case);
        (case, scenario)
    }

    /// The random draws of sample `s`, one per random axis.
    fn draws(&self, s: u32) -> Vec<Draw> {
        let f = &self.sweep.file;
        let mut rng = SplitMix64::stream(f.sweep.seed, s as u64);
        f.random
            .iter()
            .map(|r| match r.distribution() {
                Distribution::Uniform(lo, hi) => Draw::Uniform(rng.uniform(lo, hi)),
                Distribution::Misalignment(lo, hi) => {
                    let angle = rng.uniform(lo, hi).to_radians();
                    let azimuth = rng.uniform(0.0, std::f64::consts::TAU);
                    Draw::Misalignment { angle, azimuth }
                }
            })
            .collect()
    }

    /// The scenario of a case. Fills the case's derived columns. A
    /// combination that fails the scenario's checks is `Err(message)`.
    fn build(&self, case: &mut CaseSpec) -> Result<LoadedScenario, String> {
        let f = &self.sweep.file;
        let cell = &self.cell(case.cell);
        let base_name = cell
            .iter()
            .find(|(k, _)| k == "scenario")
            .and_then(|(_, v)| v.as_str())
            .unwrap_or(&f.sweep.base);
        let base = &self.bases[base_name];
        let mut t = base.table.clone();
        for (k, v) in &f.sweep.set {
            set_path(&mut t, k, v.clone())?;
        }
        for (k, v) in cell.iter().filter(|(k, _)| k != "scenario") {
            set_path(&mut t, k, v.clone())?;
        }
        let draws = self.draws(case.sample);
        for (r, d) in f.random.iter().zip(&draws) {
            if let Draw::Uniform(v) = d {
                set_path(&mut t, &r.field, toml::Value::Float(*v))?;
            }
        }
        let mut sc: Scenario = t
            .try_into()
            .map_err(|e: toml::de::Error| e.message().trim().to_string())?;
        let mut col = self.first_random;
        for (r, d) in f.random.iter().zip(&draws) {
            match d {
                Draw::Uniform(_) => col += 1,
                Draw::Misalignment { angle, azimuth } => {
                    col += 2;
                    if r.field == "kinematic.t0" {
                        let t0 = sc.kinematic.t0;
                        let n = (t0[0] * t0[0] + t0[1] * t0[1] + t0[2] * t0[2]).sqrt();
                        let v = [
                            n * angle.sin() * azimuth.cos(),
                            n * angle.sin() * azimuth.sin(),
                            n * angle.cos(),
                        ];
                        sc.kinematic.t0 = v;
                        for x in v {
                            case.values[col] = Cell::Float(x);
                            col += 1;
                        }
                    } else {
                        let pt = misalignment_pan_tilt(*angle, *azimuth);
                        sc.robot_loop.offset_deg = pt;
                        for x in pt {
                            case.values[col] = Cell::Float(x);
                            col += 1;
                        }
                    }
                }
            }
        }
        if f.sweep.repeats > 1 {
            sc.scene.seed = sc.scene.seed.wrapping_add(case.repeat as u64);
            if let Some(c) = case.values.last_mut() {
                *c = Cell::Int(sc.scene.seed as i64);
            }
        }
        sc.scenario.name = format!("{}-case{:06}", f.sweep.name, case.index);
        let loaded = LoadedScenario {
            text: sc.to_toml(),
            scenario: sc,
            source: format!("{}#case{:06}", base.source, case.index),
            base_dir: base.base_dir.clone(),
        };
        loaded
            .scenario
            .validate()
            .map_err(|e| InputError::from_field(&loaded.source, &loaded.text, &e).to_string())?;
        Ok(loaded)
    }

    /// The scenario case `index` runs, or why the combination is refused.
    pub fn scenario(&self, index: u64) -> Result<LoadedScenario, String> {
        self.case_and_scenario(index).1
    }
}

/// One random draw.
#[derive(Debug, Clone, Copy)]
enum Draw {
    Uniform(f64),
    Misalignment { angle: f64, azimuth: f64 },
}

/// A value in a group label: text bare, numbers as `name=value` with the
/// last part of the field path.
fn label_of(field: &str, v: &toml::Value) -> String {
    let short = field.rsplit('.').next().unwrap_or(field);
    match v {
        toml::Value::String(s) => s.clone(),
        toml::Value::Float(f) => format!("{short}={}", super::value::short_float(*f)),
        other => format!("{short}={other}"),
    }
}

/// The sweep-file path of grid axis `i`'s value `j` (element `k` of `n`).
fn value_path(i: usize, j: usize, k: usize, n: usize) -> String {
    if n > 1 {
        format!("grid[{i}].values[{j}][{k}]")
    } else {
        format!("grid[{i}].values[{j}]")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pan_tilt_keeps_the_angle() {
        for (a, z) in [(10.0f64, 0.3), (45.0, 2.0), (60.0, 4.5)] {
            let [pan, tilt] = misalignment_pan_tilt(a.to_radians(), z);
            let cfg = crate::world::RobotLoopConfig {
                offset_deg: [pan, tilt],
                ..Default::default()
            };
            let d = cfg.translation_direction(&crate::camera::Pose::IDENTITY);
            let angle = d.z.clamp(-1.0, 1.0).acos().to_degrees();
            assert!((angle - a).abs() < 1e-9, "{a} → {angle}");
        }
    }

    #[test]
    fn set_path_writes_nested_and_indexed() {
        let mut t: toml::Table = toml::from_str("[a]\nx = [1, 2]\n").unwrap();
        set_path(&mut t, "a.x[1]", toml::Value::Integer(5)).unwrap();
        set_path(&mut t, "b.c.d", toml::Value::Boolean(true)).unwrap();
        assert_eq!(t["a"]["x"][1].as_integer(), Some(5));
        assert_eq!(t["b"]["c"]["d"].as_bool(), Some(true));
        assert!(set_path(&mut t, "a.x[7]", toml::Value::Integer(1)).is_err());
    }

    #[test]
    fn fnv_is_stable() {
        assert_eq!(fnv1a(&[b"a"]), fnv1a(&[b"a"]));
        assert_ne!(fnv1a(&[b"ab"]), fnv1a(&[b"a", b"b"]));
    }
}

#[cfg(test)]
mod plan_tests {
    use super::*;
    use crate::study::file::{parse_sweep, LoadedSweep};

    fn plan(text: &str) -> Result<Plan, InputError> {
        let file = parse_sweep(text, "t.toml")?;
        Plan::new(LoadedSweep {
            file,
            source: "t.toml".into(),
            base_dir: std::env::temp_dir(),
            text: text.into(),
        })
    }

    const TEXT: &str = r#"
[sweep]
name = "p"
base = "robot-vel22-discrete"
seed = 9
samples = 5
repeats = 2
[[grid]]
field = "law.lambda"
range = { from = 0.1, to = 10.0, steps = 3, scale = "log" }
[[grid]]
field = "control.mode"
values = ["discrete", "continuous"]
[[random]]
field = "robot_loop.offset_deg"
misalignment_deg = [5.0, 60.0]
[[random]]
field = "robot_loop.speed"
uniform = [0.02, 0.08]
"#;

    #[test]
    fn cases_are_a_function_of_the_file() {
        let a = plan(TEXT).unwrap();
        let b = plan(TEXT).unwrap();
        assert_eq!(a.len(), 3 * 2 * 5 * 2);
        assert_eq!(a.fingerprint(), b.fingerprint());
        // Any order gives the same case.
        for i in (0..a.len()).rev() {
            assert_eq!(a.case(i), b.case(i));
        }
        let c = a.case(13);
        assert_eq!((c.cell, c.sample, c.repeat), (1, 1, 1));
        // Log range ends exact, middle geometric.
        assert_eq!(a.case(0).values[0], Cell::Float(0.1));
        assert_eq!(a.case(a.len() - 1).values[0], Cell::Float(10.0));
        let mid = a.case(20).values[0].as_f64().unwrap();
        assert!((mid - 1.0).abs() < 1e-12, "{mid}");
        // Common random numbers: sample s draws the same in every cell.
        let idx = |cell: u64, s: u64, r: u64| (cell * 5 + s) * 2 + r;
        let s1 = &a.case(idx(0, 1, 0)).values[2..];
        let s1_other_cell = &a.case(idx(1, 1, 0)).values[2..];
        assert_eq!(s1[..5], s1_other_cell[..5]);
        // Repeats: distinct scene seeds.
        assert_ne!(a.case(0).values.last(), a.case(1).values.last());
        // Another seed, other draws; another file, another fingerprint.
        let other = plan(&TEXT.replace("seed = 9", "seed = 10")).unwrap();
        assert_ne!(other.case(0).values[2], a.case(0).values[2]);
        assert_ne!(other.fingerprint(), a.fingerprint());
    }

    #[test]
    fn misalignment_is_in_range_and_applied() {
        let a = plan(TEXT).unwrap();
        for i in 0..a.len() {
            let (c, sc) = a.case_and_scenario(i);
            let m = c.values[2].as_f64().unwrap();
            assert!((5.0..60.0).contains(&m), "{m}");
            let sc = sc.unwrap().scenario;
            let [pan, tilt] = sc.robot_loop.offset_deg;
            assert_eq!(c.values[4], Cell::Float(pan));
            assert_eq!(c.values[5], Cell::Float(tilt));
            let d = sc
                .robot_loop
                .translation_direction(&crate::camera::Pose::IDENTITY);
            assert!((d.z.acos().to_degrees() - m).abs() < 1e-9);
            assert_eq!(sc.scene.seed, 1 + c.repeat as u64);
        }
    }

    #[test]
    fn shards_partition_the_cases() {
        let a = plan(TEXT).unwrap();
        let mut all: Vec<u64> = (1..=7)
            .flat_map(|k| a.shard(k, 7).collect::<Vec<_>>())
            .collect();
        all.sort();
        assert_eq!(all, (0..a.len()).collect::<Vec<_>>());
    }

    #[test]
    fn bad_axes_are_located() {
        let e = plan(&TEXT.replace("field = \"control.mode\"", "field = \"control.mood\""))
            .unwrap_err();
        assert_eq!(e.field.as_deref(), Some("grid[1].values[0]"), "{e}");
        assert!(e.to_string().contains("mood"), "{e}");
        assert!(e.line.is_some(), "{e}");
        let e = plan(&TEXT.replace(
            "values = [\"discrete\", \"continuous\"]",
            "values = [\"discrete\", 3]",
        ))
        .unwrap_err();
        assert_eq!(e.field.as_deref(), Some("grid[1].values[1]"), "{e}");
        let e = plan(&TEXT.replace("steps = 3", "steps = 0")).unwrap_err();
        assert_eq!(e.field.as_deref(), Some("grid[0].range.steps"), "{e}");
        let e =
            plan(&TEXT.replace("base = \"robot-vel22-discrete\"", "base = \"nope\"")).unwrap_err();
        assert_eq!(e.field.as_deref(), Some("sweep.base"), "{e}");
        let e = plan(&TEXT.replace(
            "misalignment_deg = [5.0, 60.0]",
            "misalignment_deg = [5.0, 95.0]",
        ))
        .unwrap_err();
        assert_eq!(
            e.field.as_deref(),
            Some("random[0].misalignment_deg"),
            "{e}"
        );
        let e = plan(&TEXT.replace(
            "uniform = [0.02, 0.08]",
            "uniform = [0.02, 0.08]\nbogus = 1",
        ))
        .unwrap_err();
        assert!(e.to_string().contains("bogus"), "{e}");
        assert_eq!((e.line, e.column), (Some(20), Some(1)), "{e}");
    }
}
