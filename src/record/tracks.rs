//! Tracked regions in the recording: every track matched in the current
//! pair as a box over the segmentation image, labelled with its id, verdict
//! and confidence, coloured by verdict, and each track's confidence as a
//! series.
//!
//! | entity | what |
//! |--------|------|
//! | `detection/segmentation/tracks` | boxes of the tracks matched this pair, coloured by verdict |
//! | `detection/segmentation/track_labels` | `T<id> <verdict> <confidence>` above each box |
//! | `plots/detection/track_confidence/T<id>` | a track's confidence per pair |

use super::Recorder;
use crate::detect::{MotionType, Tracker};

/// Margin (pixels) by which a track's box surrounds its region's box, so
/// that both stay visible.
const MARGIN: f32 = 2.0;

/// Height (pixels) above a track's box at which its label is anchored.
const LABEL_LIFT: f32 = 6.0;

/// Colour of a verdict.
fn colour(m: MotionType) -> [u8; 3] {
    match m {
        MotionType::Approaching => [255, 150, 0],
        MotionType::Lateral => [60, 220, 90],
        MotionType::Receding => [70, 160, 255],
        MotionType::Unknown => [200, 200, 200],
    }
}

impl Recorder {
    /// Logs the tracks matched at `iteration` (an empty set clears the boxes).
    pub fn log_tracks(&self, tracker: &Tracker, iteration: u32) {
        let live = || {
            tracker
                .tracks()
                .iter()
                .filter(move |t| t.last_iteration == iteration && t.missed == 0)
        };
        let boxes = rerun::Boxes2D::from_mins_and_sizes(
            live().map(|t| [t.bbox[0] as f32 - MARGIN, t.bbox[1] as f32 - MARGIN]),
            live().map(|t| {
                [
                    (t.bbox[2] - t.bbox[0]) as f32 + 2.0 * MARGIN,
                    (t.bbox[3] - t.bbox[1]) as f32 + 2.0 * MARGIN,
                ]
            }),
        )
        .with_colors(live().map(|t| colour(t.verdict)));
        self.log("detection/segmentation/tracks", &boxes);
        // The labels above the boxes (the regions' own labels sit below).
        let labels = rerun::Points2D::new(live().map(|t| {
            [
                0.5 * (t.bbox[0] + t.bbox[2]) as f32,
                t.bbox[1] as f32 - MARGIN - LABEL_LIFT,
            ]
        }))
        .with_radii([0.5])
        .with_labels(live().map(|t| format!("T{} {} {:.2}", t.id, t.verdict.label(), t.confidence)))
        .with_colors(live().map(|t| colour(t.verdict)))
        .with_show_labels(true);
        self.log("detection/segmentation/track_labels", &labels);
        for t in live() {
            self.log(
                format!("plots/detection/track_confidence/T{}", t.id),
                &rerun::Scalars::single(t.confidence),
            );
        }
    }
}
