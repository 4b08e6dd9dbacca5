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
// The sweep report (`crate::study::figure`) draws with the same font,
// encoding and colours.
#[cfg(feature = "study")]
pub(crate) use draw::{encode_png, register_font};
#[cfg(feature = "study")]
pub(crate) use figure::PALETTE;

use crate::run::RunError;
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

/// Reads `input` (`.csv` or `.rrd`), lays out `figure` and writes it to
/// `out` as PNG (creating its folder). The title is `title`, or the input's
/// file stem. An input that cannot be read or lacks the series, and an
/// output path that cannot be written, are `RunError::Input` (exit status
/// 2, naming the path; the output is checked before the figure is drawn,
/// and no file is written); a figure that cannot be drawn is
/// `RunError::Failed`.
pub fn plot_file(
    input: &Path,
    out: &Path,
    figure: Figure,
    title: Option<&str>,
) -> Result<PlotSummary, RunError> {
    let table = RunTable::read(input)?;
    let stem = input
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let panels = figure.panels(&table)?;
    crate::run::check_output(out, "figure", true)?;
    let canvas = Canvas::default();
    let png = render_png(
        &panels,
        &format!("{} — {}", title.unwrap_or(&stem), figure.caption()),
        canvas,
    )
    .map_err(RunError::Failed)?;
    let unwritable = |p: &Path, e: std::io::Error| {
        RunError::Input(crate::scenario::InputError::plain(
            p.display().to_string(),
            format!("cannot write figure: {e}"),
        ))
    };
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| unwritable(dir, e))?;
    }
    std::fs::write(out, png).map_err(|e| unwritable(out, e))?;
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
