//! Gray images shared by the renderer, the estimators and the recorder.
//!
//! A [`GrayImage`] stores `f32` intensities (gray levels, nominally 0–255)
//! row-major: pixel `(i, j)` (column `i`, row `j`) is `data[j * width + i]`,
//! with its centre at continuous pixel coordinates `(i + 0.5, j + 0.5)` (see
//! [`crate::camera`]).

/// A row-major gray image with `f32` samples.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct GrayImage {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// `width * height` samples, row-major.
    pub data: Vec<f32>,
}

impl GrayImage {
    /// A black image of the given size.
    pub fn new(width: usize, height: usize) -> Self {
        Self {
            width,
            height,
            data: vec![0.0; width * height],
        }
    }

    /// Wraps existing samples; `None` when the length does not match.
    pub fn from_vec(width: usize, height: usize, data: Vec<f32>) -> Option<Self> {
        (data.len() == width * height).then_some(Self {
            width,
            height,
            data,
        })
    }

    /// Converts 8-bit samples.
    pub fn from_u8(width: usize, height: usize, data: &[u8]) -> Option<Self> {
        (data.len() == width * height).then(|| Self {
            width,
            height,
            data: data.iter().map(|&v| v as f32).collect(),
        })
    }

    /// Resizes in place (reusing the allocation when it is large enough) and
    /// fills with zeros.
    pub fn reset(&mut self, width: usize, height: usize) {
        self.width = width;
        self.height = height;
        self.data.clear();
        self.data.resize(width * height, 0.0);
    }

    /// Sets the size to `width × height` without clearing the samples kept
    /// from before (new ones are 0): for callers that then overwrite every
    /// sample, which saves a pass over the buffer.
    pub fn resize_for_overwrite(&mut self, width: usize, height: usize) {
        self.width = width;
        self.height = height;
        self.data.resize(width * height, 0.0);
    }

    /// The sample at column `i`, row `j`.
    #[inline]
    pub fn get(&self, i: usize, j: usize) -> f32 {
        self.data[j * self.width + i]
    }

    /// Sets the sample at column `i`, row `j`.
    #[inline]
    pub fn set(&mut self, i: usize, j: usize, v: f32) {
        self.data[j * self.width + i] = v;
    }

    /// Row `j` as a slice.
    #[inline]
    pub fn row(&self, j: usize) -> &[f32] {
        &self.data[j * self.width..(j + 1) * self.width]
    }

    /// Writes the image as 8-bit samples (rounded, clamped to 0–255) into
    /// `out`, reusing its allocation.
    pub fn to_u8_into(&self, out: &mut Vec<u8>) {
        out.clear();
        out.extend(self.data.iter().map(|&v| v.round().clamp(0.0, 255.0) as u8));
    }

    /// The image as 8-bit samples.
    pub fn to_u8(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(self.data.len());
        self.to_u8_into(&mut out);
        out
    }

    /// Whether every sample is finite.
    pub fn all_finite(&self) -> bool {
        self.data.iter().all(|v| v.is_finite())
    }
}
