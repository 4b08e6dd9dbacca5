//! The viewer layout (blueprint): the report's four plots (Figs. 7–10), the
//! 3D view and camera of robot runs, and only the views that get data.
//!
//! Robot runs: the 3D world (arm, scene, camera frustum) takes the top-left
//! 62% × 68% of the viewport (42%), the camera image and the segmentation
//! sit beside it, and the plots are tabs below, the four report plots in
//! one row first. Kinematic runs: the four plots in a 2×2 grid take 70% of
//! the width, the FOE, affine and τc views are stacked beside them. The
//! blueprint and selection panels start collapsed; the time panel starts on
//! the timeline of the report's figures (`iteration` in simulation,
//! `sim_time` on the robot); robot runs open on their last frame.

use crate::legend::{extent, least_covered_corner, Corner};
use rerun::blueprint::components::{PanelState, PlayState};
use rerun::blueprint::{
    Blueprint, BlueprintActivation, BlueprintPanel, ContainerLike, Grid, Horizontal,
    SelectionPanel, Spatial2DView, Spatial3DView, Tabs, TimePanel, TimeSeriesView, Vertical,
};
use rerun::external::re_log_types::LogMsg;
use rerun::external::re_sdk_types::blueprint::archetypes::{EyeControls3D, PlotLegend};
use rerun::external::re_sdk_types::blueprint::components::{Corner2D, Eye3DKind};
use rerun::{AsComponents, SerializedComponentBatch};
use std::collections::BTreeMap;

/// What a run records, which decides the views shown.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LayoutSpec {
    /// The robot world (§6.2): 3D view, camera image, joints.
    pub robot: bool,
    /// The law observes the FOE (Eq. 8): the FOE view shows the estimate.
    pub foe_law: bool,
    /// The observation holds the affine parameters (Eqs. 18, 20, 22): the
    /// affine and τc views.
    pub affine: bool,
    /// `[detection]` is on: the segmentation view and the detection metrics.
    pub detection: bool,
    /// `[estimator.filter]` is on: the filtered-against-raw and innovation
    /// views, the first tab of robot runs.
    pub filter: bool,
}

/// A view of the layout: its title and the entity paths it shows (with
/// `/**` for a subtree).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ViewSpec {
    /// Title.
    pub name: &'static str,
    /// The viewer class: `TimeSeries`, `Spatial3D` or `Spatial2D`.
    pub class: &'static str,
    /// Entity paths shown (`/plots/foe/**`).
    pub contents: Vec<&'static str>,
}

/// What the blueprint learns from the data: the points of each plot group
/// (`plots/<group>/…`, x on the layout's timeline) and the point the 3D
/// view looks at.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LayoutData {
    points: BTreeMap<String, Vec<(f64, f64)>>,
    /// The 3D view's look target (world frame, metres).
    pub target: Option<[f64; 3]>,
}

impl LayoutData {
    /// Adds a point of the series at `path` (`plots/<group>/<name>`).
    pub fn add_point(&mut self, path: &str, x: f64, y: f64) {
        let Some(group) = path
            .strip_prefix("plots/")
            .and_then(|r| r.split('/').next())
        else {
            return;
        };
        match self.points.get_mut(group) {
            Some(v) => v.push((x, y)),
            None => {
                let mut v = Vec::with_capacity(1024);
                v.push((x, y));
                self.points.insert(group.to_string(), v);
            }
        }
    }

    /// The legend corner of a view showing `contents` that hides the
    /// fewest points, or `None` without data.
    fn legend_corner(&self, contents: &[&str]) -> Option<Corner> {
        let groups: Vec<&Vec<(f64, f64)>> = contents
            .iter()
            .filter_map(|c| {
                let g = c.strip_prefix("/plots/")?.trim_end_matches("/**");
                self.points.get(g)
            })
            .collect();
        let all = groups.iter().flat_map(|v| v.iter());
        let (x, (y0, y1)) = extent(all.clone())?;
        // The viewer pads the value axis a little.
        let pad = 0.05 * (y1 - y0);
        // The viewer's legend is small: about 15% of a panel wide, 22% tall.
        Some(least_covered_corner(
            all,
            x,
            (y0 - pad, y1 + pad),
            (0.15, 0.22),
        ))
    }
}

impl ViewSpec {
    fn series(name: &'static str, contents: &[&'static str]) -> Self {
        Self {
            name,
            class: "TimeSeries",
            contents: contents.to_vec(),
        }
    }

    /// The view and its properties (`view/<id>/<Archetype>` batches).
    fn view_with(&self, data: &LayoutData, props: &mut Properties) -> ContainerLike {
        let view = self.view();
        if let ContainerLike::View(v) = &view {
            let base = v.blueprint_path().to_string();
            let base = base.trim_start_matches('/');
            match self.class {
                "TimeSeries" => {
                    let corner = match data.legend_corner(&self.contents) {
                        Some(Corner::UpperLeft) => Corner2D::LeftTop,
                        Some(Corner::LowerRight) => Corner2D::RightBottom,
                        Some(Corner::LowerLeft) => Corner2D::LeftBottom,
                        Some(Corner::UpperRight) | None => Corner2D::RightTop,
                    };
                    let legend = PlotLegend::new().with_corner(corner);
                    props.push((format!("{base}/PlotLegend"), legend.as_serialized_batches()));
                }
                "Spatial3D" => {
                    if let Some(t) = data.target {
                        // From the side, between two gantry legs, slightly
                        // above: the wrist, the camera frustum and the
                        // floor it looks at, about 2.6 m away.
                        let eye = EyeControls3D::new()
                            .with_kind(Eye3DKind::Orbital)
                            .with_position([
                                (t[0] + 0.9) as f32,
                                (t[1] - 2.4) as f32,
                                (t[2] + 0.5) as f32,
                            ])
                            .with_look_target([t[0] as f32, t[1] as f32, (t[2] - 0.3) as f32])
                            .with_eye_up([0.0, 0.0, 1.0]);
                        props.push((format!("{base}/EyeControls3D"), eye.as_serialized_batches()));
                    }
                }
                _ => {}
            }
        }
        view
    }

    fn view(&self) -> ContainerLike {
        let origin = common_origin(&self.contents);
        let contents: Vec<String> = self.contents.iter().map(|c| c.to_string()).collect();
        match self.class {
            "Spatial3D" => Spatial3DView::new(self.name)
                .with_origin(origin)
                .with_contents(contents)
                .into(),
            "Spatial2D" => Spatial2DView::new(self.name)
                .with_origin(origin)
                .with_contents(contents)
                .into(),
            _ => TimeSeriesView::new(self.name)
                .with_origin(origin)
                .with_contents(contents)
                .into(),
        }
    }
}

/// The longest common path prefix of the contents (the view's origin).
fn common_origin(contents: &[&str]) -> String {
    let parts: Vec<Vec<&str>> = contents
        .iter()
        .map(|c| {
            c.trim_end_matches("/**")
                .split('/')
                .filter(|s| !s.is_empty())
                .collect()
        })
        .collect();
    let mut common: Vec<&str> = parts.first().cloned().unwrap_or_default();
    for p in &parts[1.min(parts.len())..] {
        let n = common.iter().zip(p).take_while(|(a, b)| a == b).count();
        common.truncate(n);
    }
    format!("/{}", common.join("/"))
}

/// The four plots of the report's figures.
fn report_views() -> [ViewSpec; 4] {
    [
        ViewSpec::series("Translation (U, V, W)", &["/plots/translation/**"]),
        ViewSpec::series("Rotation (A, B)", &["/plots/rotation/**"]),
        ViewSpec::series("Task function ‖s − s*‖", &["/plots/task/**"]),
        ViewSpec::series("Angle T / optical axis (deg)", &["/plots/angle/**"]),
    ]
}

/// The filter's three views (issue 13): what the law gets against the raw
/// estimate, the innovation's Mahalanobis distance against its gate, and
/// the innovation of `U/Z0, V/Z0` (the raw estimate's noise, at its scale).
fn filter_views() -> [ViewSpec; 3] {
    [
        ViewSpec::series(
            "Filter: raw (thin) vs filtered (thick) estimate",
            &["/plots/filter/**"],
        ),
        ViewSpec::series(
            "Innovation: Mahalanobis d vs gate (above: gated)",
            &["/plots/innovation/**"],
        ),
        ViewSpec::series(
            "Innovation of U/Z0, V/Z0 (raw − predicted, 1/s)",
            &["/plots/innovation_uv/**"],
        ),
    ]
}

/// The views beside (kinematic) or below (robot) the report plots.
fn extra_views(spec: &LayoutSpec) -> Vec<ViewSpec> {
    let mut v = Vec::new();
    let foe_name = if spec.foe_law || spec.robot {
        "FOE (Eq. 8): estimate and truth"
    } else {
        "Exact FOE (U/W, V/W)"
    };
    v.push(ViewSpec::series(
        foe_name,
        &["/plots/foe/**", "/plots/foe_true/**"],
    ));
    if spec.affine {
        v.push(ViewSpec::series(
            "Affine a1…a6 (Eq. 11)",
            &["/plots/affine/**"],
        ));
        v.push(ViewSpec::series(
            "τc: estimate and Z0/W",
            &["/plots/tau/**"],
        ));
    }
    if spec.robot {
        v.push(ViewSpec::series("Joint positions", &["/plots/joints/**"]));
        v.push(ViewSpec::series(
            "Joint velocities",
            &["/plots/joint_velocities/**"],
        ));
    }
    if spec.detection {
        v.push(ViewSpec::series(
            "Detection metrics",
            &["/plots/detection/**"],
        ));
    }
    v
}

/// The camera group of robot runs: the image with normal flow and FOE
/// points, and the segmentation with region boxes.
fn camera_views(spec: &LayoutSpec) -> Vec<ViewSpec> {
    let mut v = vec![ViewSpec {
        name: "Camera: image, normal flow, FOE (red) and true FOE (green)",
        class: "Spatial2D",
        contents: vec!["/world/camera/image/**"],
    }];
    if spec.detection {
        v.push(ViewSpec {
            name: "Moving regions (Fig. 16): segmentation and boxes",
            class: "Spatial2D",
            contents: vec!["/detection/segmentation/**"],
        });
    }
    v
}

fn world_view() -> ViewSpec {
    ViewSpec {
        name: "World: arm, scene, camera frustum; T (green) and optical axis (red)",
        class: "Spatial3D",
        contents: vec!["/world/**"],
    }
}

/// Every view of the layout for `spec`, in order.
pub fn views(spec: &LayoutSpec) -> Vec<ViewSpec> {
    let mut v = Vec::new();
    if spec.robot {
        v.push(world_view());
        v.extend(camera_views(spec));
    }
    if spec.robot && spec.filter {
        v.extend(filter_views());
    }
    v.extend(report_views());
    v.extend(extra_views(spec));
    v
}

/// View properties to log into the blueprint store: path and batches.
pub(crate) type Properties = Vec<(String, Vec<SerializedComponentBatch>)>;

fn stack(views: &[ViewSpec], data: &LayoutData, props: &mut Properties) -> ContainerLike {
    Vertical::new(views.iter().map(|v| v.view_with(data, props))).into()
}

/// The blueprint for `spec` (see the module doc) and the view properties
/// (legend corners, the 3D eye) that `rerun::blueprint` has no builder for.
pub fn blueprint(spec: &LayoutSpec, data: &LayoutData) -> (Blueprint, Properties) {
    let mut props = Properties::new();
    let report = report_views();
    let extras = extra_views(spec);
    let root: ContainerLike = if spec.robot {
        let four = Grid::new(report.iter().map(|v| v.view_with(data, &mut props)))
            .with_grid_columns(4)
            .with_name("Report figure (Figs. 13–15)");
        let mut tabs: Vec<ContainerLike> = Vec::new();
        if spec.filter {
            let f = Grid::new(filter_views().iter().map(|v| v.view_with(data, &mut props)))
                .with_grid_columns(3)
                .with_name("Filter: raw vs filtered, innovation");
            tabs.push(f.into());
        }
        tabs.push(four.into());
        tabs.extend(extras.iter().map(|v| v.view_with(data, &mut props)));
        let world = world_view().view_with(data, &mut props);
        let top = Horizontal::new([world, stack(&camera_views(spec), data, &mut props)])
            .with_column_shares([0.68, 0.32]);
        Vertical::new([top.into(), Tabs::new(tabs).into()])
            .with_row_shares([0.62, 0.38])
            .into()
    } else {
        let four =
            Grid::new(report.iter().map(|v| v.view_with(data, &mut props))).with_grid_columns(2);
        Horizontal::new([four.into(), stack(&extras, data, &mut props)])
            .with_column_shares([0.7, 0.3])
            .into()
    };
    let timeline = if spec.robot { "sim_time" } else { "iteration" };
    // Robot runs open on their last frame (the aligned camera, the last
    // segmentation); the plots show the whole run.
    let play = if spec.robot {
        PlayState::Following
    } else {
        PlayState::Paused
    };
    let bp = quiet_blueprint(root, timeline, play);
    (bp, props)
}

/// A blueprint of `root` alone (no automatic views) with the side panels
/// and the time panel collapsed, on `timeline` in `play` state: how every
/// recording of dynservo opens.
pub(crate) fn quiet_blueprint(
    root: impl Into<ContainerLike>,
    timeline: &str,
    play: PlayState,
) -> Blueprint {
    Blueprint::new(root)
        .with_auto_views(false)
        .with_blueprint_panel(BlueprintPanel::new().with_state(PanelState::Collapsed))
        .with_selection_panel(SelectionPanel::new().with_state(PanelState::Collapsed))
        .with_time_panel(
            TimePanel::new()
                .with_state(PanelState::Collapsed)
                .with_timeline(timeline)
                .with_play_state(play),
        )
}

/// Sends the blueprint of `spec` to `rec`, with its view properties logged
/// into the same blueprint store before the activation command.
pub(crate) fn send(
    rec: &rerun::RecordingStream,
    spec: &LayoutSpec,
    data: &LayoutData,
) -> Result<(), String> {
    let (bp, props) = blueprint(spec, data);
    send_with_properties(rec, &bp, props)
}

/// Sends `bp` to `rec`, with `props` (view properties the blueprint
/// builders have no setter for, `view/<id>/<Archetype>`) logged into the
/// same blueprint store before the activation command.
pub(crate) fn send_with_properties(
    rec: &rerun::RecordingStream,
    bp: &Blueprint,
    props: Properties,
) -> Result<(), String> {
    // The SDK builds the blueprint's messages only to send them: capture
    // them from a scratch stream.
    let (scratch, storage) = rerun::RecordingStreamBuilder::new("dynservo")
        .memory()
        .map_err(|e| e.to_string())?;
    let activation = BlueprintActivation {
        make_active: true,
        make_default: true,
    };
    bp.send(&scratch, activation).map_err(|e| e.to_string())?;
    let (mut msgs, mut command) = (Vec::new(), None);
    for m in storage.take() {
        match m {
            LogMsg::BlueprintActivationCommand(c) => command = Some(c),
            m if m.store_id().is_blueprint() => msgs.push(m),
            _ => {}
        }
    }
    let command = command.ok_or("the blueprint has no activation command")?;
    let store = command.blueprint_id.clone();
    let (props_rec, props_storage) =
        rerun::RecordingStreamBuilder::new(store.application_id().clone())
            .recording_id(store.recording_id().clone())
            .blueprint()
            .memory()
            .map_err(|e| e.to_string())?;
    props_rec.set_time_sequence("blueprint", 0);
    for (path, batches) in props {
        props_rec
            .log_serialized_batches(path, false, batches)
            .map_err(|e| e.to_string())?;
    }
    msgs.extend(
        props_storage
            .take()
            .into_iter()
            .filter(|m| matches!(m, LogMsg::ArrowMsg(..))),
    );
    rec.send_blueprint(msgs, command);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn origins_are_the_common_prefix() {
        assert_eq!(
            common_origin(&["/plots/foe/**", "/plots/foe_true/**"]),
            "/plots"
        );
        assert_eq!(common_origin(&["/world/**"]), "/world");
        assert_eq!(common_origin(&["/plots/angle/**"]), "/plots/angle");
    }

    #[test]
    fn views_follow_what_is_recorded() {
        let names = |s: LayoutSpec| -> Vec<&str> { views(&s).iter().map(|v| v.name).collect() };
        let kin_affine = names(LayoutSpec {
            affine: true,
            ..LayoutSpec::default()
        });
        assert!(kin_affine.contains(&"Exact FOE (U/W, V/W)"));
        assert!(!kin_affine.iter().any(|n| n.starts_with("World")));
        let kin_foe = names(LayoutSpec {
            foe_law: true,
            ..LayoutSpec::default()
        });
        assert!(!kin_foe.iter().any(|n| n.starts_with("Affine")));
        let robot = names(LayoutSpec {
            robot: true,
            affine: true,
            detection: true,
            ..LayoutSpec::default()
        });
        assert!(robot[0].starts_with("World") && robot[2].starts_with("Moving regions"));
        assert!(robot.contains(&"Detection metrics"));
        assert!(!robot.iter().any(|n| n.starts_with("Filter")));
        let filtered = names(LayoutSpec {
            robot: true,
            affine: true,
            filter: true,
            ..LayoutSpec::default()
        });
        assert!(filtered.iter().any(|n| n.starts_with("Filter: raw")));
        assert!(filtered
            .iter()
            .any(|n| n.starts_with("Innovation: Mahalanobis")));
    }
}
