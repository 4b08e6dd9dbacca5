//! Camera model shared by every part of dynservo.
//!
//! Conventions (the report's Fig. 2 and Eq. 2): camera frame x right, y down,
//! z along the optical axis. The report's equations are written in
//! *focal-length units* (normalised image coordinates, focal length 1): a point
//! `(X, Y, Z)` in the camera frame projects to `(x, y) = (X/Z, Y/Z)`.
//! Images are sampled in *pixels*; [`Intrinsics`] converts between the two.
//! The two kinds of image point have distinct types, [`PixelPoint`] and
//! [`FocalPoint`], so that they cannot be mixed up.
//!
//! Pixel convention: pixel `(i, j)` (column `i`, row `j`) covers the square
//! `[i, i+1) × [j, j+1)` in continuous pixel coordinates, so its centre is
//! `(i + 0.5, j + 0.5)`. The default principal point is the image centre
//! `(width/2, height/2)`.

use std::fmt;

/// A point in continuous pixel coordinates (`u` to the right, `v` down).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PixelPoint {
    /// Horizontal pixel coordinate.
    pub u: f64,
    /// Vertical pixel coordinate.
    pub v: f64,
}

/// A point in normalised image coordinates (focal-length units).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FocalPoint {
    /// Horizontal coordinate, `X / Z`.
    pub x: f64,
    /// Vertical coordinate, `Y / Z`.
    pub y: f64,
}

impl FocalPoint {
    /// Creates a point from its focal-unit coordinates.
    pub const fn new(x: f64, y: f64) -> Self {
        Self { x, y }
    }

    /// Euclidean norm of the point (its distance from the principal point).
    pub fn norm(&self) -> f64 {
        self.x.hypot(self.y)
    }

    /// Whether both coordinates are finite.
    pub fn is_finite(&self) -> bool {
        self.x.is_finite() && self.y.is_finite()
    }
}

/// Why a set of intrinsics is unusable.
#[derive(Debug, Clone, PartialEq)]
pub enum CameraError {
    /// Width or height is zero.
    ZeroSize,
    /// A focal length is zero, negative or not finite.
    BadFocal(f64),
    /// The principal point is not finite.
    BadPrincipalPoint,
    /// The field of view is outside the open interval (0°, 180°).
    BadFieldOfView(f64),
}

impl fmt::Display for CameraError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CameraError::ZeroSize => write!(f, "image width and height must be at least 1 pixel"),
            CameraError::BadFocal(v) => write!(f, "focal length must be finite and > 0 (got {v})"),
            CameraError::BadPrincipalPoint => write!(f, "principal point must be finite"),
            CameraError::BadFieldOfView(d) => {
                write!(f, "field of view must be in (0°, 180°) (got {d}°)")
            }
        }
    }
}

impl std::error::Error for CameraError {}

/// Pinhole intrinsics of a camera, in pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    /// Image width in pixels.
    pub width: usize,
    /// Image height in pixels.
    pub height: usize,
    /// Horizontal focal length in pixels.
    pub fx: f64,
    /// Vertical focal length in pixels.
    pub fy: f64,
    /// Principal point, horizontal pixel coordinate.
    pub cx: f64,
    /// Principal point, vertical pixel coordinate.
    pub cy: f64,
}

impl Intrinsics {
    /// The report's camera (§6.2): 182×128 pixels, about 35° horizontal field
    /// of view, square pixels, principal point at the image centre.
    pub fn report_default() -> Self {
        Self::from_hfov(182, 128, 35f64.to_radians()).expect("valid default camera")
    }

    /// Intrinsics from a horizontal field of view (radians), square pixels and
    /// the principal point at the image centre.
    pub fn from_hfov(width: usize, height: usize, hfov_rad: f64) -> Result<Self, CameraError> {
        if width == 0 || height == 0 {
            return Err(CameraError::ZeroSize);
        }
        let deg = hfov_rad.to_degrees();
        if !(hfov_rad.is_finite() && hfov_rad > 0.0 && hfov_rad < std::f64::consts::PI) {
            return Err(CameraError::BadFieldOfView(deg));
        }
        let f = width as f64 / 2.0 / (hfov_rad / 2.0).tan();
        Self::new(width, height, f, f, width as f64 / 2.0, height as f64 / 2.0)
    }

    /// Checked constructor from explicit values.
    pub fn new(
        width: usize,
        height: usize,
        fx: f64,
        fy: f64,
        cx: f64,
        cy: f64,
    ) -> Result<Self, CameraError> {
        let k = Self {
            width,
            height,
            fx,
            fy,
            cx,
            cy,
        };
        k.validate()?;
        Ok(k)
    }

    /// Checks that the intrinsics describe a usable camera.
    pub fn validate(&self) -> Result<(), CameraError> {
        if self.width == 0 || self.height == 0 {
            return Err(CameraError::ZeroSize);
        }
        for f in [self.fx, self.fy] {
            if !(f.is_finite() && f > 0.0) {
                return Err(CameraError::BadFocal(f));
            }
        }
        if !(self.cx.is_finite() && self.cy.is_finite()) {
            return Err(CameraError::BadPrincipalPoint);
        }
        Ok(())
    }

    /// Pixel coordinates to focal-length units.
    pub fn to_focal(&self, p: PixelPoint) -> FocalPoint {
        FocalPoint {
            x: (p.u - self.cx) / self.fx,
            y: (p.v - self.cy) / self.fy,
        }
    }

    /// Focal-length units to pixel coordinates.
    pub fn to_pixel(&self, p: FocalPoint) -> PixelPoint {
        PixelPoint {
            u: self.cx + self.fx * p.x,
            v: self.cy + self.fy * p.y,
        }
    }

    /// Focal-unit coordinates of the centre of pixel `(i, j)`.
    pub fn pixel_centre_focal(&self, i: usize, j: usize) -> FocalPoint {
        self.to_focal(PixelPoint {
            u: i as f64 + 0.5,
            v: j as f64 + 0.5,
        })
    }

    /// The image rectangle in focal units: `(x_min, x_max, y_min, y_max)`.
    pub fn focal_bounds(&self) -> (f64, f64, f64, f64) {
        let lo = self.to_focal(PixelPoint { u: 0.0, v: 0.0 });
        let hi = self.to_focal(PixelPoint {
            u: self.width as f64,
            v: self.height as f64,
        });
        (lo.x, hi.x, lo.y, hi.y)
    }

    /// Image width and height in focal units (`W_I`, `H_I` of §4.1).
    pub fn focal_size(&self) -> (f64, f64) {
        (self.width as f64 / self.fx, self.height as f64 / self.fy)
    }

    /// Horizontal field of view in radians.
    pub fn hfov(&self) -> f64 {
        2.0 * (self.width as f64 / 2.0 / self.fx).atan()
    }

    /// Clips a focal-unit point to the image rectangle along the ray from the
    /// principal point: the point itself when inside, else the point where the
    /// segment from the principal point towards it leaves the image. This is
    /// what the sign-count FOE of §4.1 can see of an FOE outside the image.
    /// Returns the clipped point and whether clipping happened. A point that
    /// is not finite is returned unchanged with `true`.
    pub fn clip_to_image(&self, p: FocalPoint) -> (FocalPoint, bool) {
        let (x0, x1, y0, y1) = self.focal_bounds();
        if !p.is_finite() {
            return (p, true);
        }
        if p.x >= x0 && p.x <= x1 && p.y >= y0 && p.y <= y1 {
            return (p, false);
        }
        // Largest s in (0, 1] with s * p inside the rectangle (which contains 0).
        let mut s: f64 = 1.0;
        if p.x > x1 {
            s = s.min(x1 / p.x);
        }
        if p.x < x0 {
            s = s.min(x0 / p.x);
        }
        if p.y > y1 {
            s = s.min(y1 / p.y);
        }
        if p.y < y0 {
            s = s.min(y0 / p.y);
        }
        (
            FocalPoint {
                x: p.x * s,
                y: p.y * s,
            },
            true,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_camera_matches_report() {
        let k = Intrinsics::report_default();
        assert_eq!((k.width, k.height), (182, 128));
        assert!((k.hfov().to_degrees() - 35.0).abs() < 1e-9);
        let (w, h) = k.focal_size();
        assert!((w - 2.0 * 17.5f64.to_radians().tan()).abs() < 1e-12);
        assert!((h / w - 128.0 / 182.0).abs() < 1e-12);
    }

    #[test]
    fn pixel_focal_round_trip() {
        let k = Intrinsics::new(320, 240, 300.0, 310.0, 161.0, 119.0).unwrap();
        let p = PixelPoint { u: 12.25, v: 200.5 };
        let q = k.to_pixel(k.to_focal(p));
        assert!((p.u - q.u).abs() < 1e-12 && (p.v - q.v).abs() < 1e-12);
    }

    #[test]
    fn clipping_keeps_direction() {
        let k = Intrinsics::report_default();
        let (x0, x1, _, y1) = k.focal_bounds();
        let (c, clipped) = k.clip_to_image(FocalPoint::new(10.0, 0.0));
        assert!(clipped && (c.x - x1).abs() < 1e-12 && c.y == 0.0);
        let (c, clipped) = k.clip_to_image(FocalPoint::new(-1.0, 4.0));
        assert!(clipped && (c.y - y1).abs() < 1e-12);
        assert!((c.x / c.y + 0.25).abs() < 1e-12 && c.x > x0);
        let (c, clipped) = k.clip_to_image(FocalPoint::new(0.01, 0.02));
        assert!(!clipped && c == FocalPoint::new(0.01, 0.02));
    }

    #[test]
    fn bad_cameras_are_errors() {
        assert_eq!(
            Intrinsics::from_hfov(0, 10, 0.5),
            Err(CameraError::ZeroSize)
        );
        assert!(matches!(
            Intrinsics::from_hfov(10, 10, 0.0),
            Err(CameraError::BadFieldOfView(_))
        ));
        assert!(matches!(
            Intrinsics::from_hfov(10, 10, std::f64::consts::PI),
            Err(CameraError::BadFieldOfView(_))
        ));
        assert!(matches!(
            Intrinsics::new(10, 10, 0.0, 1.0, 5.0, 5.0),
            Err(CameraError::BadFocal(_))
        ));
        assert!(Intrinsics::new(10, 10, 1.0, 1.0, f64::NAN, 5.0).is_err());
    }
}

/// A rigid pose `world_from_camera`: maps camera-frame coordinates to world
/// coordinates (`p_world = rotation * p_cam + translation`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Rotation from the camera frame to the world frame.
    pub rotation: glam::DQuat,
    /// Position of the camera centre in the world frame.
    pub translation: glam::DVec3,
}

impl Pose {
    /// The identity pose.
    pub const IDENTITY: Pose = Pose {
        rotation: glam::DQuat::IDENTITY,
        translation: glam::DVec3::ZERO,
    };

    /// Maps a camera-frame point to the world frame.
    pub fn transform_point(&self, p: glam::DVec3) -> glam::DVec3 {
        self.rotation * p + self.translation
    }

    /// Maps a world-frame point to the camera frame.
    pub fn inverse_transform_point(&self, p: glam::DVec3) -> glam::DVec3 {
        self.rotation.inverse() * (p - self.translation)
    }

    /// The optical axis (camera +z) in the world frame.
    pub fn optical_axis(&self) -> glam::DVec3 {
        self.rotation * glam::DVec3::Z
    }

    /// Whether all components are finite.
    pub fn is_finite(&self) -> bool {
        self.rotation.is_finite() && self.translation.is_finite()
    }

    /// A camera at `eye` looking at `target`, with the image "down" (camera
    /// +y) as close as possible to `down` (for a floor scene with world z up,
    /// `down = -Z`).
    pub fn look_at(eye: glam::DVec3, target: glam::DVec3, down: glam::DVec3) -> Pose {
        let z = (target - eye).normalize();
        let x = down.cross(z).normalize();
        let y = z.cross(x);
        let m = glam::DMat3::from_cols(x, y, z);
        Pose {
            rotation: glam::DQuat::from_mat3(&m),
            translation: eye,
        }
    }
}
