//! Drawing [`Panel`]s with plotters into an RGB buffer, in the bundled DejaVu
//! Sans, and encoding the result as PNG.
//!
//! Legends go in the corner of each chart that the curves cross least, so
//! they do not hide the data.

use super::figure::{Panel, Trace};
use crate::legend::{extent, least_covered_corner, Corner};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::sync::OnceLock;

/// DejaVu Sans (Bitstream Vera licence, `assets/fonts/DejaVu-LICENSE`).
static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

/// Registers the bundled font as plotters' `sans-serif` (once). Fails only
/// if the bundled file were not a font.
pub(crate) fn register_font() -> Result<(), String> {
    static DONE: OnceLock<Result<(), String>> = OnceLock::new();
    DONE.get_or_init(|| {
        plotters::style::register_font("sans-serif", FontStyle::Normal, FONT)
            .map_err(|_| "the bundled font could not be loaded".to_string())
    })
    .clone()
}

/// The size of a figure, pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Canvas {
    /// Width.
    pub width: u32,
    /// Height.
    pub height: u32,
}

impl Default for Canvas {
    fn default() -> Self {
        Self {
            width: 1600,
            height: 1100,
        }
    }
}

/// `[lo, hi]` of the values, padded by 6% (a flat series gets a band
/// around its value).
fn padded(lo: f64, hi: f64) -> (f64, f64) {
    let span = hi - lo;
    if span > 1e-12 * (lo.abs() + hi.abs()).max(1e-300) && span.is_finite() {
        (lo - 0.06 * span, hi + 0.06 * span)
    } else {
        let d = (0.1 * lo.abs()).max(1e-3);
        (lo - d, hi + d)
    }
}

fn bounds(traces: &[Trace]) -> ((f64, f64), (f64, f64)) {
    match extent(traces.iter().flat_map(|t| &t.points)) {
        None => ((0.0, 1.0), (0.0, 1.0)),
        Some(((x0, x1), (y0, y1))) => {
            let x = if x1 > x0 {
                (x0, x1)
            } else {
                (x0 - 0.5, x1 + 0.5)
            };
            (x, padded(y0, y1))
        }
    }
}

/// The legend position that hides the fewest points (see [`crate::legend`]).
fn legend_corner(traces: &[Trace], x: (f64, f64), y: (f64, f64)) -> SeriesLabelPosition {
    let points: Vec<&(f64, f64)> = traces.iter().flat_map(|t| &t.points).collect();
    // The legend box is about a third of a panel wide, 30% tall.
    match least_covered_corner(points.iter().copied(), x, y, (0.35, 0.30)) {
        Corner::UpperRight => SeriesLabelPosition::UpperRight,
        Corner::UpperLeft => SeriesLabelPosition::UpperLeft,
        Corner::LowerRight => SeriesLabelPosition::LowerRight,
        Corner::LowerLeft => SeriesLabelPosition::LowerLeft,
    }
}

fn rgb(c: [u8; 3]) -> RGBColor {
    RGBColor(c[0], c[1], c[2])
}

fn draw_panel(area: &DrawingArea<BitMapBackend<'_>, Shift>, p: &Panel) -> Result<(), String> {
    let e = |e: DrawingAreaErrorKind<_>| e.to_string();
    let (x, y) = bounds(&p.traces);
    let mut chart = ChartBuilder::on(area)
        .caption(&p.title, ("sans-serif", 28))
        .margin(14)
        .x_label_area_size(56)
        .y_label_area_size(96)
        .build_cartesian_2d(x.0..x.1, y.0..y.1)
        .map_err(e)?;
    chart
        .configure_mesh()
        .x_desc(&p.x_label)
        .y_desc(&p.y_label)
        .label_style(("sans-serif", 19))
        .axis_desc_style(("sans-serif", 21))
        .light_line_style(RGBColor(235, 235, 235))
        .bold_line_style(RGBColor(205, 205, 205))
        .x_labels(8)
        .y_labels(7)
        .draw()
        .map_err(e)?;
    for t in &p.traces {
        let color = rgb(t.color);
        let style = color.stroke_width(3);
        let drawn = if t.dashed {
            chart
                .draw_series(DashedLineSeries::new(
                    t.points.iter().copied(),
                    10,
                    7,
                    style,
                ))
                .map_err(e)?
        } else {
            chart
                .draw_series(LineSeries::new(t.points.iter().copied(), style))
                .map_err(e)?
        };
        drawn.label(&t.name).legend(move |(lx, ly)| {
            PathElement::new(vec![(lx, ly), (lx + 28, ly)], color.stroke_width(4))
        });
    }
    chart
        .configure_series_labels()
        .position(legend_corner(&p.traces, x, y))
        .margin(12)
        .label_font(("sans-serif", 20))
        .background_style(WHITE.mix(0.9))
        .border_style(RGBColor(150, 150, 150))
        .draw()
        .map_err(e)?;
    Ok(())
}

/// Draws `panels` (in a grid: one column for one panel, two columns
/// otherwise) under `title`, and returns the PNG bytes.
pub fn render_png(panels: &[Panel], title: &str, canvas: Canvas) -> Result<Vec<u8>, String> {
    register_font()?;
    let (w, h) = (canvas.width, canvas.height);
    let mut buf = vec![255u8; w as usize * h as usize * 3];
    {
        let e = |e: DrawingAreaErrorKind<_>| e.to_string();
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(e)?;
        let (head, body) = root.split_vertically(64);
        head.draw_text(
            title,
            &("sans-serif", 30).into_font().color(&BLACK),
            (24, 18),
        )
        .map_err(e)?;
        let cols = if panels.len() == 1 { 1 } else { 2 };
        let rows = panels.len().div_ceil(cols).max(1);
        for (area, p) in body.split_evenly((rows, cols)).iter().zip(panels) {
            draw_panel(area, p)?;
        }
        root.present().map_err(e)?;
    }
    encode_png(&buf, w, h)
}

/// Encodes a `w` × `h` RGB buffer (3 bytes a pixel, rows top to bottom) as
/// an 8-bit RGB PNG.
pub(crate) fn encode_png(buf: &[u8], w: u32, h: u32) -> Result<Vec<u8>, String> {
    let mut png = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut png, w, h);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut wr = enc.write_header().map_err(|e| e.to_string())?;
        wr.write_image_data(buf).map_err(|e| e.to_string())?;
    }
    Ok(png)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn trace(points: Vec<(f64, f64)>) -> Trace {
        Trace {
            name: "t".into(),
            color: [255, 0, 0],
            points,
            dashed: false,
        }
    }

    #[test]
    fn legends_go_where_the_curves_are_not() {
        let falling = trace((0..=100).map(|i| (i as f64, 100.0 - i as f64)).collect());
        let (x, y) = bounds(std::slice::from_ref(&falling));
        assert_eq!(
            legend_corner(std::slice::from_ref(&falling), x, y),
            SeriesLabelPosition::UpperRight
        );
        let rising = trace((0..=100).map(|i| (i as f64, i as f64)).collect());
        let (x, y) = bounds(std::slice::from_ref(&rising));
        assert_eq!(
            legend_corner(std::slice::from_ref(&rising), x, y),
            SeriesLabelPosition::UpperLeft
        );
    }

    #[test]
    fn flat_and_empty_series_get_a_drawable_range() {
        let ((x0, x1), (y0, y1)) = bounds(&[trace(vec![(3.0, 5.0)])]);
        assert!(x0 < 3.0 && x1 > 3.0 && y0 < 5.0 && y1 > 5.0);
        let ((x0, x1), (y0, y1)) = bounds(&[]);
        assert!(x0 < x1 && y0 < y1);
    }

    #[test]
    fn a_figure_is_a_png_with_text_and_curves() {
        let panels = vec![Panel {
            title: "Angle".into(),
            x_label: "iteration".into(),
            y_label: "degrees".into(),
            traces: vec![trace(
                (0..50)
                    .map(|i| (i as f64, 30.0 * (-0.1 * i as f64).exp()))
                    .collect(),
            )],
        }];
        let png = render_png(
            &panels,
            "test",
            Canvas {
                width: 640,
                height: 400,
            },
        )
        .unwrap();
        let dec = png::Decoder::new(std::io::Cursor::new(png));
        let mut r = dec.read_info().unwrap();
        let mut buf = vec![0; r.output_buffer_size().unwrap()];
        let info = r.next_frame(&mut buf).unwrap();
        assert_eq!((info.width, info.height), (640, 400));
        // The red curve is drawn, and so is dark text (title, ticks).
        let px: Vec<&[u8]> = buf.chunks(3).collect();
        let red = px
            .iter()
            .filter(|p| p[0] > 200 && p[1] < 60 && p[2] < 60)
            .count();
        let dark = px
            .iter()
            .filter(|p| p[0] < 60 && p[1] < 60 && p[2] < 60)
            .count();
        assert!(red > 300, "{red} red pixels");
        assert!(dark > 300, "{dark} dark pixels");
        // Text is in the title strip (the top 64 px scaled to this canvas).
        let title_dark = px[..640 * 60].iter().filter(|p| p[0] < 60).count();
        assert!(title_dark > 50, "{title_dark}");
    }
}
