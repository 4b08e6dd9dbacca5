//! The filter's series (issue 13, `[estimator.filter]`): what the law gets
//! against the raw estimate, and the innovation against its gate.

use super::Recorder;
use crate::filter::{FilterConfig, FilterStep, Update};

/// `(path, legend name, colour, width)` of the filter's series: raw thin
/// and light, filtered thick and dark, in the colours of U (red) and V
/// (blue) of the report plots.
const SERIES: &[(&str, &str, [u8; 3], f32)] = &[
    ("plots/filter/raw_uz", "U/Z0 raw", [251, 154, 153], 1.0),
    (
        "plots/filter/filtered_uz",
        "U/Z0 filtered",
        [228, 26, 28],
        2.5,
    ),
    ("plots/filter/raw_vz", "V/Z0 raw", [166, 206, 227], 1.0),
    (
        "plots/filter/filtered_vz",
        "V/Z0 filtered",
        [55, 126, 184],
        2.5,
    ),
    ("plots/filter/raw_x", "FOE x raw", [251, 154, 153], 1.0),
    (
        "plots/filter/filtered_x",
        "FOE x filtered",
        [228, 26, 28],
        2.5,
    ),
    ("plots/filter/raw_y", "FOE y raw", [166, 206, 227], 1.0),
    (
        "plots/filter/filtered_y",
        "FOE y filtered",
        [55, 126, 184],
        2.5,
    ),
    ("plots/innovation/d", "Mahalanobis d", [152, 78, 163], 2.0),
    ("plots/innovation/gate", "gate √χ²", [150, 150, 150], 1.0),
    (
        "plots/innovation_uv/uz",
        "U/Z0: raw − predicted",
        [228, 26, 28],
        1.5,
    ),
    (
        "plots/innovation_uv/vz",
        "V/Z0: raw − predicted",
        [55, 126, 184],
        1.5,
    ),
];

impl Recorder {
    /// Logs the styles of the filter's series (once, static).
    pub fn log_filter_styles(&self) {
        for (path, name, color, width) in SERIES {
            let style = rerun::SeriesLines::new()
                .with_names([*name])
                .with_colors([*color])
                .with_widths([*width])
                .with_aggregation_policy(rerun::components::AggregationPolicy::Off);
            self.log_static(*path, &style);
        }
    }

    /// Logs one tick of the filter (at the current time): raw and filtered
    /// `U/Z0, V/Z0` (or FOE), the innovation's Mahalanobis distance
    /// `d = sqrt(yᵀ S⁻¹ y)` and its gate, the innovation of `U/Z0, V/Z0`,
    /// and an event for a gated measurement or a restart.
    pub fn log_filter(&self, step: &FilterStep, cfg: &FilterConfig, iteration: u32) {
        match step {
            FilterStep::Affine { raw, during, step } => {
                // Eq. 22's U/Z0 = −a1 − B_obs, V/Z0 = −a4 + A_obs.
                let uz = |a1: f64| -a1 - during.b;
                let vz = |a4: f64| -a4 + during.a;
                self.scalar("plots/filter/raw_uz", uz(raw[0]));
                self.scalar("plots/filter/raw_vz", vz(raw[3]));
                self.scalar("plots/filter/filtered_uz", uz(step.filtered.a1()));
                self.scalar("plots/filter/filtered_vz", vz(step.filtered.a4()));
                self.scalar("plots/innovation/gate", cfg.gate.sqrt());
                if matches!(step.update, Update::Accepted | Update::Gated) {
                    // The state holds −U/Z0, −V/Z0.
                    self.scalar("plots/innovation_uv/uz", -step.innovation[0]);
                    self.scalar("plots/innovation_uv/vz", -step.innovation[3]);
                }
            }
            FilterStep::Foe { raw, step } => {
                self.scalar("plots/filter/raw_x", raw[0]);
                self.scalar("plots/filter/raw_y", raw[1]);
                self.scalar("plots/filter/filtered_x", step.filtered.foe.x);
                self.scalar("plots/filter/filtered_y", step.filtered.foe.y);
                self.scalar("plots/innovation/gate", cfg.foe_gate.sqrt());
            }
            FilterStep::PredictOnly => {}
        }
        let u = step.update();
        if matches!(u, Update::Accepted | Update::Gated) {
            self.scalar("plots/innovation/d", step.distance2().sqrt());
        }
        if matches!(u, Update::Gated | Update::Reset) {
            self.event(&format!(
                "iteration {iteration}: filter {} (d² = {:.1})",
                u.code(),
                step.distance2()
            ));
        }
    }
}
