//! `dynservo plot`: the report's figures as PNG, from a run's CSV table or
//! its `.rrd` recording, without the viewer.
//!
//! - `table`: [`RunTable`], the per-iteration series of a run.
//! - `figure`: [`Figure`], what each figure shows, as panels of series (the
//!   report's four-panel layout of Figs. 7–10, the affine parameters, the
//!   joints, the detection metrics).
//! - `draw`: the panels drawn with plotters into a pixel buffer, in the
//!   bundled DejaVu Sans (`assets/fonts`, no system font is read), encoded
//!   as an 8-bit RGB PNG.

mod draw;
mod figure;
mod table;

pub use draw::{render_png, Canvas};
pub use figure::{Figure, Panel, Trace};
pub use table::RunTable;

use crate::scenario::InputError;
use std::path::Path;

/// What `dynservo plot` wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct PlotSummary {
    /// The PNG written.
    pub out: String,
    /// Its size in pixels.
    pub size: (u32, u32),
    /// Panels drawn.
    pub panels: usize,
    /// Points drawn over all traces.
    pub points: usize,
}

/// Why a figure could not be made.
#[derive(Debug)]
pub enum PlotError {
    /// The input cannot be read or lacks the series the figure needs
    /// (exit status 2).
    Input(InputError),
    /// Drawing or writing the PNG failed (exit status 1).
    Output(String),
}

impl std::fmt::Display for PlotError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PlotError::Input(e) => e.fmt(f),
            PlotError::Output(m) => f.write_str(m),
        }
    }
}

impl std::error::Error for PlotError {}

impl From<InputError> for PlotError {
    fn from(e: InputError) -> Self {
        PlotError::Input(e)
    }
}

/// Reads `input` (`.csv` or `.rrd`), lays out `figure` and writes it to
/// `out` as PNG. The title is `title`, or the input's file stem.
pub fn plot_file(
    input: &Path,
    out: &Path,
    figure: Figure,
    title: Option<&str>,
) -> Result<PlotSummary, PlotError> {
    let table = RunTable::read(input)?;
    let stem = input
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let panels = figure.panels(&table)?;
    let canvas = Canvas::default();
    let png = render_png(
        &panels,
        &format!("{} — {}", title.unwrap_or(&stem), figure.caption()),
        canvas,
    )
    .map_err(PlotError::Output)?;
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .map_err(|e| PlotError::Output(format!("{}: {e}", dir.display())))?;
    }
    std::fs::write(out, png).map_err(|e| PlotError::Output(format!("{}: {e}", out.display())))?;
    Ok(PlotSummary {
        out: out.display().to_string(),
        size: (canvas.width, canvas.height),
        panels: panels.len(),
        points: panels
            .iter()
            .flat_map(|p| &p.traces)
            .map(|t| t.points.len())
            .sum(),
    })
}
