//! dynservo: visual servoing with dynamic image parameters.
//!
//! A workbench for the report "Visual servoing using dynamic image
//! parameters" (Sundareswaran, Bouthemy, Chaumette): the camera's optical axis
//! is steered onto its unknown direction of translation from the focus of
//! expansion (Eq. 8) or the 2D affine motion parameters (Eqs. 18, 20, 22).
//! See `docs/ARCHITECTURE.md` for the data flow.

#![warn(missing_docs)]

pub mod bench;
pub mod camera;
#[cfg(feature = "cli")]
pub mod cli;
pub mod control;
pub mod detect;
pub mod error;
pub mod filter;
/// Harnesses of the fuzz targets (`fuzz/`), shared with the replay test.
#[doc(hidden)]
pub mod fuzzing;
pub mod image;
pub mod legend;
pub mod motion;
pub mod observation;
#[cfg(feature = "plot")]
pub mod plot;
#[cfg(feature = "rerun")]
pub mod record;
pub mod render;
pub mod robot;
pub mod run;
pub mod scenario;
pub mod scene;
pub mod servo;
mod simd;
#[cfg(test)]
mod simd_tests;
#[cfg(feature = "study")]
pub mod study;
pub mod world;
