//! [`Figure`]: which series each figure shows, panel by panel.

use super::table::RunTable;
use crate::scenario::InputError;

/// A figure kind (`--what`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
pub enum Figure {
    /// The report's four panels (Figs. 7–10): translation U, V, W; rotation
    /// A, B; task-function norm; angle between T and the optical axis.
    #[default]
    Report,
    /// The affine parameters (Eq. 17): a1, a4; a2, a3, a5, a6; τc against
    /// its truth; the FOE against its truth.
    Affine,
    /// Joint positions and velocities (robot recordings).
    Joints,
    /// Detection metrics (IoU, false-positive fraction) and the angle
    /// (recordings of runs with `[detection]`).
    Detection,
}

/// One line of a panel.
#[derive(Debug, Clone, PartialEq)]
pub struct Trace {
    /// Legend text.
    pub name: String,
    /// RGB colour.
    pub color: [u8; 3],
    /// `(x, y)` points, finite, in x order.
    pub points: Vec<(f64, f64)>,
    /// Drawn dashed (a ground truth beside its estimate).
    pub dashed: bool,
}

/// One chart of a figure.
#[derive(Debug, Clone, PartialEq)]
pub struct Panel {
    /// Title above the chart.
    pub title: String,
    /// x-axis label.
    pub x_label: String,
    /// y-axis label.
    pub y_label: String,
    /// The lines.
    pub traces: Vec<Trace>,
}

/// Colours of the report's figures' series (colour-blind-safe set).
pub(crate) const PALETTE: [[u8; 3]; 8] = [
    [228, 26, 28],
    [55, 126, 184],
    [77, 175, 74],
    [152, 78, 163],
    [255, 127, 0],
    [166, 86, 40],
    [247, 129, 191],
    [90, 90, 90],
];

impl Figure {
    /// The figure's subtitle.
    pub fn caption(self) -> &'static str {
        match self {
            Figure::Report => {
                "velocities, task function and alignment angle (report Figs. 7–10, 13–15)"
            }
            Figure::Affine => "2D affine motion parameters (Eq. 17), τc and FOE",
            Figure::Joints => "joint positions and velocities",
            Figure::Detection => "moving-object detection (§6.3)",
        }
    }

    /// The panels of this figure for `table`. Missing series the figure
    /// needs are an input error naming the file and what it lacks.
    pub fn panels(self, table: &RunTable) -> Result<Vec<Panel>, InputError> {
        // The kinematic world is in focal units per time-step (§6.1); the
        // robot's translation is in m/s, its rotation in rad/s (§6.2).
        let (x_label, t_unit, r_unit, tau_unit) = if table.time_is_iterations() {
            (
                "iteration",
                "focal units / time-step",
                "rad / time-step",
                "time-steps",
            )
        } else {
            ("time (s)", "m/s", "rad/s", "s")
        };
        let trace = |col: &str, name: &str, i: usize, dashed: bool| -> Option<Trace> {
            let s = table.column(col)?;
            Some(Trace {
                name: name.to_string(),
                color: PALETTE[i % PALETTE.len()],
                points: s.iter().map(|&(k, v)| (table.x_of(k), v)).collect(),
                dashed,
            })
        };
        let panel = |title: &str, y: &str, traces: Vec<Option<Trace>>| Panel {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y.into(),
            traces: traces.into_iter().flatten().collect(),
        };
        let panels = match self {
            Figure::Report => vec![
                panel(
                    "Translation T = (U, V, W)",
                    t_unit,
                    vec![
                        trace("U", "U", 0, false),
                        trace("V", "V", 1, false),
                        trace("W", "W", 2, false),
                    ],
                ),
                panel(
                    "Rotation Ω = (A, B)",
                    r_unit,
                    vec![trace("A", "A", 0, false), trace("B", "B", 1, false)],
                ),
                panel(
                    "Task function ‖s − s*‖",
                    "norm",
                    vec![trace("task_error", "‖s − s*‖", 3, false)],
                ),
                panel(
                    "Angle between T and the optical axis",
                    "degrees",
                    vec![trace("angle_deg", "angle", 4, false)],
                ),
            ],
            Figure::Affine => vec![
                panel(
                    "a1, a4: image-centre flow",
                    "focal units",
                    vec![trace("a1", "a1", 0, false), trace("a4", "a4", 1, false)],
                ),
                panel(
                    "a2, a3, a5, a6: flow gradients",
                    "1 / time-step",
                    vec![
                        trace("a2", "a2", 2, false),
                        trace("a3", "a3", 3, false),
                        trace("a5", "a5", 4, false),
                        trace("a6", "a6", 5, false),
                    ],
                ),
                panel(
                    "Time to collision τc",
                    tau_unit,
                    vec![
                        trace("tau_c", "estimate", 7, false),
                        trace("tau_c_true", "truth Z0/W", 1, true),
                    ],
                ),
                panel(
                    "Focus of expansion",
                    "focal units",
                    vec![
                        trace("foe_x", "x", 0, false),
                        trace("foe_y", "y", 1, false),
                        trace("foe_true_x", "true x", 0, true),
                        trace("foe_true_y", "true y", 1, true),
                    ],
                ),
            ],
            Figure::Joints => {
                let joints = table.joints();
                let traces = |prefix: &str| {
                    joints
                        .iter()
                        .map(|&i| trace(&format!("{prefix}{i}"), &format!("{prefix}{i}"), i, false))
                        .collect()
                };
                vec![
                    panel("Joint positions", "m or rad", traces("q")),
                    panel("Joint velocities", "m/s or rad/s", traces("dq")),
                ]
            }
            Figure::Detection => vec![
                panel(
                    "Detection quality",
                    "fraction",
                    vec![
                        trace("iou", "IoU with the true mask", 2, false),
                        trace(
                            "false_positive_fraction",
                            "false-positive fraction",
                            0,
                            false,
                        ),
                    ],
                ),
                panel(
                    "Angle between T and the optical axis",
                    "degrees",
                    vec![trace("angle_deg", "angle", 4, false)],
                ),
            ],
        };
        let missing: Vec<&str> = panels
            .iter()
            .filter(|p| p.traces.is_empty())
            .map(|p| p.title.as_str())
            .collect();
        if !missing.is_empty() {
            let hint = match self {
                Figure::Joints | Figure::Detection => {
                    " (these series are only in the .rrd recording of a robot run)"
                }
                _ => "",
            };
            return Err(InputError::plain(
                &table.source,
                format!("no data for {}{hint}", missing.join(", ")),
            ));
        }
        Ok(panels)
    }
}
