//! One rendered camera frame: gray image plus ground-truth buffers.

use crate::camera::Intrinsics;
use crate::image::GrayImage;
use crate::scene::BACKGROUND_ID;

/// A rendered frame. Every buffer is row-major, pixel `(i, j)` at `j * width + i`,
/// and the depth and id buffers are sampled exactly at the pixel centres
/// `(i + 0.5, j + 0.5)`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Frame {
    /// Gray levels (nominally 0–255, anti-aliased, with sensor noise if enabled).
    pub gray: GrayImage,
    /// Depth along the optical axis (camera z) in metres; 0 where no surface is seen.
    pub depth: GrayImage,
    /// Object id per pixel: [`crate::scene::FLOOR_ID`], clutter ids,
    /// [`crate::scene::MOVING_BOX_ID`], or [`crate::scene::BACKGROUND_ID`].
    pub ids: Vec<u16>,
    /// Index of the frame (seeds the sensor noise).
    pub frame_index: u64,
}

impl Frame {
    /// An empty frame sized for `k` (allocate once, reuse every frame).
    pub fn new(k: &Intrinsics) -> Self {
        let mut f = Frame::default();
        f.resize(k.width, k.height);
        f
    }

    /// Resizes all buffers (no allocation when the size is unchanged).
    pub fn resize(&mut self, width: usize, height: usize) {
        if self.gray.width != width
            || self.gray.height != height
            || self.ids.len() != width * height
        {
            self.gray.reset(width, height);
            self.depth.reset(width, height);
            self.ids.clear();
            self.ids.resize(width * height, BACKGROUND_ID);
        }
    }

    /// Image width in pixels.
    pub fn width(&self) -> usize {
        self.gray.width
    }

    /// Image height in pixels.
    pub fn height(&self) -> usize {
        self.gray.height
    }

    /// 8-bit copy of the gray image (rounded, clamped), reusing `out`.
    pub fn to_u8_into(&self, out: &mut Vec<u8>) {
        self.gray.to_u8_into(out);
    }

    /// Binary mask (1 = object `id`) of the id buffer, reusing `out`.
    pub fn mask_into(&self, id: u16, out: &mut Vec<u8>) {
        out.clear();
        out.extend(self.ids.iter().map(|&v| (v == id) as u8));
    }
}
