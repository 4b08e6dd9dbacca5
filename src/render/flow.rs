//! Exact image motion between two camera poses, from the depth and id
//! buffers of the first frame.
//!
//! For the pixel centre `(x, y)` (focal units) with depth `Z` in frame 0, the
//! scene point is `P = Z (x, y, 1)` in camera 0. Static points (floor,
//! clutter) stay put in the world; points of the moving box move with the box
//! (`P_w1 = box1 · box0⁻¹ · P_w0`). The point is re-projected in camera 1 and
//! the flow is the displacement `(x1 − x, y1 − y)` in focal units (the
//! report's image coordinates, Eq. 2): the finite-time image motion whose
//! instantaneous limit is Eq. 3.

use super::{Frame, RenderError};
use crate::camera::{Intrinsics, Pose};
use crate::image::GrayImage;
use crate::scene::MOVING_BOX_ID;

/// Per-pixel exact image motion (focal units) between two frames.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FlowField {
    /// Horizontal displacement `x1 − x0` (focal units).
    pub dx: GrayImage,
    /// Vertical displacement `y1 − y0` (focal units).
    pub dy: GrayImage,
    /// Whether the pixel sees a surface that is in front of both cameras.
    pub valid: Vec<bool>,
}

impl FlowField {
    /// Resizes (no allocation when unchanged).
    pub fn resize(&mut self, width: usize, height: usize) {
        if self.dx.width != width || self.dx.height != height || self.valid.len() != width * height
        {
            self.dx.reset(width, height);
            self.dy.reset(width, height);
            self.valid.clear();
            self.valid.resize(width * height, false);
        }
    }
}

/// Exact displacement (focal units) of the point seen at focal point
/// `(x, y)` with depth `z` in camera 0; `None` when it is behind camera 1.
pub fn point_flow(
    x: f64,
    y: f64,
    z: f64,
    cam0: &Pose,
    cam1: &Pose,
    object_motion: Option<(&Pose, &Pose)>,
) -> Option<(f64, f64)> {
    let pc = glam::DVec3::new(x * z, y * z, z);
    let mut pw = cam0.transform_point(pc);
    if let Some((b0, b1)) = object_motion {
        pw = b1.transform_point(b0.inverse_transform_point(pw));
    }
    let p1 = cam1.inverse_transform_point(pw);
    if p1.z <= 1e-9 || !p1.is_finite() {
        return None;
    }
    Some((p1.x / p1.z - x, p1.y / p1.z - y))
}

/// Fills `out` with the exact flow of every pixel of `frame` (rendered from
/// `cam0` with the moving box at `box0`) towards camera `cam1` (box at
/// `box1`). Pixels without a surface, or whose point is behind camera 1, are
/// invalid with zero flow.
pub fn exact_flow(
    k: &Intrinsics,
    frame: &Frame,
    cam0: &Pose,
    cam1: &Pose,
    box0: Option<&Pose>,
    box1: Option<&Pose>,
    out: &mut FlowField,
) -> Result<(), RenderError> {
    k.validate().map_err(RenderError::Camera)?;
    if frame.width() != k.width || frame.height() != k.height {
        return Err(RenderError::SizeMismatch);
    }
    for p in [Some(cam0), Some(cam1), box0, box1].into_iter().flatten() {
        if !p.is_finite() || p.rotation.length() < 1e-9 {
            return Err(RenderError::BadPose);
        }
    }
    let motion = match (box0, box1) {
        (Some(a), Some(b)) => Some((a, b)),
        _ => None,
    };
    out.resize(k.width, k.height);
    for j in 0..k.height {
        for i in 0..k.width {
            let p = j * k.width + i;
            let z = frame.depth.data[p] as f64;
            let f = k.pixel_centre_focal(i, j);
            let m = if frame.ids[p] == MOVING_BOX_ID {
                motion
            } else {
                None
            };
            let r = if z > 0.0 {
                point_flow(f.x, f.y, z, cam0, cam1, m)
            } else {
                None
            };
            let (dx, dy, ok) = match r {
                Some((dx, dy)) => (dx as f32, dy as f32, true),
                None => (0.0, 0.0, false),
            };
            out.dx.data[p] = dx;
            out.dy.data[p] = dy;
            out.valid[p] = ok;
        }
    }
    Ok(())
}
