//! Reading a recording back with rerun's own decoder (`re_log_encoding`).
//!
//! Used by `dynservo inspect` and by the tests that check a figure from the
//! `.rrd` a run wrote.

use re_log_encoding::Decoder;
use rerun::external::re_log_types::{LogMsg, TimelineName};
use rerun::log::Chunk;
use std::collections::{BTreeMap, BTreeSet};
use std::fmt;
use std::io::BufReader;
use std::path::Path;

/// What a recording holds.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Inspection {
    /// Every entity path with data in the recording store (not the blueprint).
    pub entities: BTreeSet<String>,
    /// Scalar series on the `iteration` timeline: entity path → `(iteration, value)`, sorted.
    pub series: BTreeMap<String, Vec<(i64, f64)>>,
    /// Number of iterations: the points of the per-iteration `plots/task/norm` series.
    pub iterations: usize,
}

impl Inspection {
    /// The series of an entity, if any.
    pub fn series(&self, path: &str) -> Option<&[(i64, f64)]> {
        self.series.get(path).map(Vec::as_slice)
    }

    /// The last logged angle between translation and optical axis, degrees.
    pub fn final_angle_deg(&self) -> Option<f64> {
        self.series("plots/angle/deg")?.last().map(|p| p.1)
    }
}

impl fmt::Display for Inspection {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "iterations: {}", self.iterations)?;
        match self.final_angle_deg() {
            Some(a) => writeln!(f, "final angle: {a:.4}°")?,
            None => writeln!(f, "final angle: (no plots/angle/deg series)")?,
        }
        writeln!(f, "entities ({}):", self.entities.len())?;
        for e in &self.entities {
            match self.series.get(e) {
                Some(s) => writeln!(f, "  {e}  ({} points)", s.len())?,
                None => writeln!(f, "  {e}")?,
            }
        }
        Ok(())
    }
}

/// Why a recording could not be read.
#[derive(Debug, Clone, PartialEq)]
pub struct InspectError(pub String);

impl fmt::Display for InspectError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for InspectError {}

/// Decodes a `.rrd` file.
pub fn read(path: &Path) -> Result<Inspection, InspectError> {
    let file = std::fs::File::open(path)
        .map_err(|e| InspectError(format!("{}: cannot open recording: {e}", path.display())))?;
    let decoder = Decoder::<LogMsg>::decode_eager(BufReader::new(file))
        .map_err(|e| InspectError(format!("{}: not a Rerun recording: {e}", path.display())))?;
    let scalar = rerun::Scalars::descriptor_scalars().component;
    let iteration = TimelineName::from("iteration");
    let mut out = Inspection::default();
    for msg in decoder {
        let msg =
            msg.map_err(|e| InspectError(format!("{}: corrupt recording: {e}", path.display())))?;
        let LogMsg::ArrowMsg(store, arrow) = msg else {
            continue;
        };
        if !store.is_recording() {
            continue;
        }
        let chunk = Chunk::from_arrow_msg(&arrow)
            .map_err(|e| InspectError(format!("{}: bad chunk: {e}", path.display())))?;
        let entity = chunk.entity_path().to_string();
        let entity = entity.trim_start_matches('/').to_string();
        if entity.starts_with("__") {
            continue;
        }
        out.entities.insert(entity.clone());
        if chunk.is_static() {
            continue;
        }
        let times: Vec<i64> = chunk
            .iter_component_indices(iteration, scalar)
            .map(|(t, _)| t.as_i64())
            .collect();
        let values: Vec<f64> = chunk
            .iter_slices::<f64>(scalar)
            .map(|s| s.first().copied().unwrap_or(f64::NAN))
            .collect();
        if times.is_empty() {
            continue;
        }
        let s = out.series.entry(entity).or_default();
        s.extend(times.into_iter().zip(values));
    }
    for s in out.series.values_mut() {
        s.sort_by_key(|p| p.0);
    }
    out.iterations = out.series("plots/task/norm").map_or(0, <[_]>::len);
    Ok(out)
}
