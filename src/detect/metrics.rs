//! Detection metrics against a ground-truth mask (the renderer's object-id
//! buffer), and the `detection` object of `run --json`.

use crate::detect::motion_type::Region;

/// How well a moving/static labelling matches the ground truth.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct DetectionMetrics {
    /// Intersection over union of the flagged pixels with the moving
    /// object(s); `None` when the ground truth has no moving pixel.
    pub iou: Option<f64>,
    /// Flagged pixels outside every moving object, over all pixels.
    pub false_positive_fraction: f64,
    /// Flagged moving pixels over moving pixels (`None` without any).
    pub recall: Option<f64>,
    /// Flagged moving pixels over flagged pixels (`None` when nothing is flagged).
    pub precision: Option<f64>,
    /// Flagged pixels over all pixels.
    pub flagged_fraction: f64,
    /// Pixels of the moving object(s) in the ground truth.
    pub ground_truth_pixels: usize,
    /// Pixels compared (the shorter of the two slices).
    pub pixels: usize,
}

/// Compares `labels` (1 = moving) with `gt_mask` (non-zero = a moving
/// object), pixel by pixel over their common length. Empty inputs give zero
/// fractions and `None` ratios, never NaN.
pub fn metrics(labels: &[u8], gt_mask: &[u8]) -> DetectionMetrics {
    let n = labels.len().min(gt_mask.len());
    let (mut tp, mut fp, mut gt) = (0usize, 0usize, 0usize);
    for (&l, &g) in labels[..n].iter().zip(&gt_mask[..n]) {
        let (l, g) = (l != 0, g != 0);
        tp += (l && g) as usize;
        fp += (l && !g) as usize;
        gt += g as usize;
    }
    let ratio = |a: usize, b: usize| (b > 0).then(|| a as f64 / b as f64);
    DetectionMetrics {
        iou: if gt > 0 { ratio(tp, gt + fp) } else { None },
        false_positive_fraction: ratio(fp, n).unwrap_or(0.0),
        recall: ratio(tp, gt),
        precision: ratio(tp, tp + fp),
        flagged_fraction: ratio(tp + fp, n).unwrap_or(0.0),
        ground_truth_pixels: gt,
        pixels: n,
    }
}

/// The `detection` object of `run --json`: `iou`, `false_positive_fraction`
/// and `labels` (the motion type of each detected region), plus the rest of
/// the metrics.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct DetectionReport {
    /// See [`DetectionMetrics::iou`] (JSON null without a moving object).
    pub iou: Option<f64>,
    /// See [`DetectionMetrics::false_positive_fraction`].
    pub false_positive_fraction: f64,
    /// Motion type of each region, e.g. `["lateral"]`.
    pub labels: Vec<String>,
    /// See [`DetectionMetrics::recall`].
    pub recall: Option<f64>,
    /// See [`DetectionMetrics::precision`].
    pub precision: Option<f64>,
    /// See [`DetectionMetrics::flagged_fraction`].
    pub flagged_fraction: f64,
}

impl DetectionReport {
    /// The report of one detection.
    pub fn new(m: &DetectionMetrics, regions: &[Region]) -> Self {
        Self {
            iou: m.iou,
            false_positive_fraction: m.false_positive_fraction,
            labels: region_labels(regions),
            recall: m.recall,
            precision: m.precision,
            flagged_fraction: m.flagged_fraction,
        }
    }
}

/// The motion-type label of every region, in order.
pub fn region_labels(regions: &[Region]) -> Vec<String> {
    regions
        .iter()
        .map(|r| r.motion.label().to_string())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_and_empty_cases() {
        let labels = [1, 1, 0, 0, 1, 0, 0, 0];
        let gt = [1, 1, 1, 0, 0, 0, 0, 0];
        let m = metrics(&labels, &gt);
        assert_eq!(m.iou, Some(2.0 / 4.0));
        assert_eq!(m.false_positive_fraction, 1.0 / 8.0);
        assert_eq!(m.recall, Some(2.0 / 3.0));
        assert_eq!(m.precision, Some(2.0 / 3.0));
        let none = metrics(&labels, &[0; 8]);
        assert_eq!(none.iou, None);
        assert_eq!(none.false_positive_fraction, 3.0 / 8.0);
        let empty = metrics(&[], &[]);
        assert_eq!(
            (empty.iou, empty.false_positive_fraction, empty.precision),
            (None, 0.0, None)
        );
        let r = DetectionReport::new(&none, &[]);
        let j = serde_json::to_value(&r).unwrap();
        assert!(j["iou"].is_null());
        assert_eq!(j["labels"], serde_json::json!([]));
        assert_eq!(j["false_positive_fraction"], 0.375);
    }
}
