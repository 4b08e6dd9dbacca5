//! The viewer layout: the report's four plots first (Figs. 7–10).

use rerun::blueprint::{Blueprint, ContainerLike, Grid, Tabs, TimeSeriesView, Vertical};

fn plot(name: &str, origin: &str) -> ContainerLike {
    TimeSeriesView::new(name).with_origin(origin).into()
}

/// The blueprint: a 2×2 grid of translation, rotation, task function and
/// angle, with tabs for the FOE and affine parameters; robot runs add the
/// 3D view, the camera image, the segmentation of moving regions and the
/// joint and detection series.
pub fn blueprint(is_robot: bool) -> Blueprint {
    let four = Grid::new([
        plot("Translation (U, V, W)", "/plots/translation"),
        plot("Rotation (A, B)", "/plots/rotation"),
        plot("Task function ‖s − s*‖", "/plots/task"),
        plot("Angle T / optical axis (deg)", "/plots/angle"),
    ])
    .with_grid_columns(2);
    let mut tabs = vec![
        plot("FOE", "/plots/foe"),
        plot("True FOE", "/plots/foe_true"),
        plot("Affine a1…a6", "/plots/affine"),
        plot("τc", "/plots/tau"),
    ];
    if is_robot {
        tabs.push(plot("Joint positions", "/plots/joints"));
        tabs.push(plot("Joint velocities", "/plots/joint_velocities"));
        tabs.push(plot("Detection metrics", "/plots/detection"));
    }
    let more = Tabs::new(tabs);
    let root: ContainerLike = if is_robot {
        let views = Tabs::new([
            rerun::blueprint::Spatial3DView::new("World")
                .with_origin("/world")
                .into(),
            rerun::blueprint::Spatial2DView::new("Camera")
                .with_origin("/world/camera/image")
                .into(),
        ]);
        Vertical::new([views.into(), four.into(), more.into()]).into()
    } else {
        Vertical::new([four.into(), more.into()]).into()
    };
    Blueprint::new(root)
}
