//! What a whole sweep writes beside its results: `summary.json` (success
//! rate and median time to 2° per group), `report.png` and
//! `comparison.rrd` (the same curves, one entity per group).

use super::row::{ResultsMeta, Row};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;

/// The figures of one group.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GroupSummary {
    /// Group label.
    pub group: String,
    /// Cases in the group.
    pub cases: usize,
    /// Cases that converged.
    pub converged: usize,
    /// `converged / cases`.
    pub success_rate: f64,
    /// Cases that could not run.
    pub errors: usize,
    /// Median time to stay below 2°, over the cases that did, s.
    pub median_time_to_2deg_s: Option<f64>,
    /// Median final angle, degrees.
    pub median_final_angle_deg: Option<f64>,
    /// Cases per status.
    pub statuses: BTreeMap<String, usize>,
}

/// `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SweepSummary {
    /// Sweep name.
    pub sweep: String,
    /// What it asks.
    pub description: String,
    /// Fingerprint of the sweep file and its bases.
    pub fingerprint: String,
    /// Cases of the sweep.
    pub cases: u64,
    /// Rows present.
    pub rows: usize,
    /// Rows that converged.
    pub converged: usize,
    /// Rows whose case could not run.
    pub errors: usize,
    /// Per group, in order of first appearance by case id.
    pub groups: Vec<GroupSummary>,
}

/// The median of some values (none for none).
pub fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    })
}

/// The summary of rows (sorted by case id).
pub fn summarize(meta: &ResultsMeta, rows: &[Row]) -> SweepSummary {
    let mut order: Vec<&str> = Vec::new();
    let mut by: BTreeMap<&str, Vec<&Row>> = BTreeMap::new();
    for r in rows {
        if !by.contains_key(r.group.as_str()) {
            order.push(&r.group);
        }
        by.entry(&r.group).or_default().push(r);
    }
    let groups = order
        .iter()
        .map(|g| {
            let rs = &by[g];
            let converged = rs.iter().filter(|r| r.converged).count();
            let mut statuses = BTreeMap::new();
            for r in rs {
                *statuses.entry(r.status.clone()).or_insert(0) += 1;
            }
            GroupSummary {
                group: g.to_string(),
                cases: rs.len(),
                converged,
                success_rate: converged as f64 / rs.len() as f64,
                errors: rs.iter().filter(|r| r.error.is_some()).count(),
                median_time_to_2deg_s: median(rs.iter().filter_map(|r| r.time_to_2deg_s).collect()),
                median_final_angle_deg: median(
                    rs.iter().filter_map(|r| r.final_angle_deg).collect(),
                ),
                statuses,
            }
        })
        .collect();
    SweepSummary {
        sweep: meta.sweep.clone(),
        description: meta.description.clone(),
        fingerprint: meta.fingerprint.clone(),
        cases: meta.cases,
        rows: rows.len(),
        converged: rows.iter().filter(|r| r.converged).count(),
        errors: rows.iter().filter(|r| r.error.is_some()).count(),
        groups,
    }
}

/// Writes `summary.json`, `report.png` and `comparison.rrd` into `dir`.
pub fn write_all(dir: &Path, meta: &ResultsMeta, rows: &[Row]) -> Result<(), String> {
    let s = summarize(meta, rows);
    let p = dir.join("summary.json");
    let text = serde_json::to_string_pretty(&s).map_err(|e| e.to_string())?;
    std::fs::write(&p, text + "\n").map_err(|e| format!("{}: {e}", p.display()))?;
    let png = super::figure::draw_report(meta, rows)?;
    let p = dir.join("report.png");
    std::fs::write(&p, png).map_err(|e| format!("{}: {e}", p.display()))?;
    super::compare::write_comparison(meta, rows, &dir.join("comparison.rrd"))
}
