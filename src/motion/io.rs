//! Reading frames (PNG, binary/ASCII PGM and PPM; gray or colour, converted
//! to gray with Rec. 601 luma) and writing 8-bit gray PNG. The format is
//! recognised by its magic bytes, not by the file name. 16-bit samples are
//! scaled to 0–255.
//!
//! A frame may have at most [`MAX_PIXELS`] pixels: the size a header claims
//! is checked before anything is allocated, so a small file that claims a
//! huge image (a "decompression bomb", e.g. a PNG header of 60000 × 60000)
//! is refused with an error instead of allocating gigabytes.

use crate::image::GrayImage;
use std::fmt;
use std::path::{Path, PathBuf};

/// Why a frame file could not be used; always names the file.
#[derive(Debug, Clone, PartialEq)]
pub struct InputError {
    /// The offending file.
    pub path: PathBuf,
    /// What is wrong, in words.
    pub message: String,
}

impl InputError {
    /// An error about `path`.
    pub fn new(path: &Path, message: impl Into<String>) -> Self {
        Self {
            path: path.to_path_buf(),
            message: message.into(),
        }
    }
}

impl fmt::Display for InputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.path.display(), self.message)
    }
}

impl std::error::Error for InputError {}

/// The largest frame [`decode_gray`] accepts, in pixels: 2²⁴ = 16 777 216
/// (4096 × 4096, 64 MiB of `f32` samples). A header claiming more is an
/// error, found before any pixel buffer is allocated.
pub const MAX_PIXELS: usize = 1 << 24;

/// Refuses a claimed `w × h` above [`MAX_PIXELS`] (or overflowing `usize`).
fn check_size(format: &str, w: usize, h: usize) -> Result<(), String> {
    match w.checked_mul(h) {
        Some(n) if n <= MAX_PIXELS => Ok(()),
        _ => Err(format!(
            "{format} image of {w}×{h} pixels is too large (at most {MAX_PIXELS} pixels)"
        )),
    }
}

/// Reads a PNG, PGM (P2/P5) or PPM (P3/P6) file as a gray image.
pub fn read_gray(path: &Path) -> Result<GrayImage, InputError> {
    let bytes =
        std::fs::read(path).map_err(|e| InputError::new(path, format!("cannot read file: {e}")))?;
    decode_gray(&bytes).map_err(|m| InputError::new(path, m))
}

/// Decodes PNG or PNM bytes as a gray image (error message without file name).
pub fn decode_gray(bytes: &[u8]) -> Result<GrayImage, String> {
    if bytes.starts_with(b"\x89PNG\r\n\x1a\n") {
        decode_png(bytes)
    } else if bytes.len() >= 2 && bytes[0] == b'P' && matches!(bytes[1], b'2' | b'3' | b'5' | b'6')
    {
        decode_pnm(bytes)
    } else {
        Err("unsupported image format (expected PNG, PGM or PPM)".into())
    }
}

fn luma(r: f32, g: f32, b: f32) -> f32 {
    0.299 * r + 0.587 * g + 0.114 * b
}

fn decode_png(bytes: &[u8]) -> Result<GrayImage, String> {
    let mut dec = png::Decoder::new(std::io::Cursor::new(bytes));
    dec.set_transformations(png::Transformations::EXPAND | png::Transformations::STRIP_16);
    let mut reader = dec.read_info().map_err(|e| format!("invalid PNG: {e}"))?;
    let header = reader.info();
    check_size("PNG", header.width as usize, header.height as usize)?;
    let size = reader.output_buffer_size().ok_or("PNG too large")?;
    let mut buf = vec![0u8; size];
    let info = reader
        .next_frame(&mut buf)
        .map_err(|e| format!("invalid PNG: {e}"))?;
    let (w, h) = (info.width as usize, info.height as usize);
    if info.bit_depth != png::BitDepth::Eight {
        return Err(format!("unsupported PNG bit depth {:?}", info.bit_depth));
    }
    let ch = match info.color_type {
        png::ColorType::Grayscale => 1,
        png::ColorType::GrayscaleAlpha => 2,
        png::ColorType::Rgb => 3,
        png::ColorType::Rgba => 4,
        png::ColorType::Indexed => return Err("unsupported indexed PNG after expansion".into()),
    };
    let mut img = GrayImage::new(w, h);
    for j in 0..h {
        let row = &buf[j * info.line_size..j * info.line_size + w * ch];
        for i in 0..w {
            let p = &row[i * ch..(i + 1) * ch];
            img.data[j * w + i] = if ch >= 3 {
                luma(p[0] as f32, p[1] as f32, p[2] as f32)
            } else {
                p[0] as f32
            };
        }
    }
    Ok(img)
}

/// Splits a PNM header: returns the tokens (magic, width, height, maxval) and
/// the offset of the raster.
fn pnm_header(bytes: &[u8], ntok: usize) -> Result<(Vec<String>, usize), String> {
    let mut toks = Vec::new();
    let mut i = 0;
    while toks.len() < ntok {
        while i < bytes.len() && (bytes[i].is_ascii_whitespace() || bytes[i] == b'#') {
            if bytes[i] == b'#' {
                while i < bytes.len() && bytes[i] != b'\n' {
                    i += 1;
                }
            } else {
                i += 1;
            }
        }
        let s = i;
        while i < bytes.len() && !bytes[i].is_ascii_whitespace() && bytes[i] != b'#' {
            i += 1;
        }
        if s == i {
            return Err("truncated PNM header".into());
        }
        toks.push(String::from_utf8_lossy(&bytes[s..i]).into_owned());
    }
    // Exactly one whitespace byte separates the header from a binary raster.
    Ok((toks, i + 1))
}

fn decode_pnm(bytes: &[u8]) -> Result<GrayImage, String> {
    let (t, start) = pnm_header(bytes, 4)?;
    let num = |s: &str, what: &str| {
        s.parse::<usize>()
            .map_err(|_| format!("invalid PNM {what} `{s}`"))
    };
    let (w, h, maxval) = (
        num(&t[1], "width")?,
        num(&t[2], "height")?,
        num(&t[3], "maxval")?,
    );
    if w == 0 || h == 0 || !(1..=65535).contains(&maxval) {
        return Err(format!("invalid PNM size {w}×{h} or maxval {maxval}"));
    }
    check_size("PNM", w, h)?;
    let colour = matches!(t[0].as_str(), "P3" | "P6");
    let ch = if colour { 3 } else { 1 };
    let n = w
        .checked_mul(h)
        .and_then(|v| v.checked_mul(ch))
        .ok_or("PNM too large")?;
    let mut samples: Vec<f32> = Vec::with_capacity(n);
    let scale = 255.0 / maxval as f32;
    match t[0].as_str() {
        "P5" | "P6" => {
            let bps = if maxval > 255 { 2 } else { 1 };
            let raster = bytes.get(start..).unwrap_or(&[]);
            if raster.len() < n * bps {
                return Err(format!(
                    "truncated PNM raster ({} of {} bytes)",
                    raster.len(),
                    n * bps
                ));
            }
            for k in 0..n {
                let v = if bps == 2 {
                    u16::from_be_bytes([raster[2 * k], raster[2 * k + 1]]) as f32
                } else {
                    raster[k] as f32
                };
                samples.push(v * scale);
            }
        }
        _ => {
            let text = std::str::from_utf8(bytes.get(start.saturating_sub(1)..).unwrap_or(&[]))
                .map_err(|_| "ASCII PNM contains non-text bytes".to_string())?;
            for tok in text.split_ascii_whitespace().take(n) {
                let v: f32 = tok
                    .parse()
                    .map_err(|_| format!("invalid PNM sample `{tok}`"))?;
                samples.push(v * scale);
            }
            if samples.len() < n {
                return Err(format!(
                    "truncated PNM raster ({} of {n} samples)",
                    samples.len()
                ));
            }
        }
    }
    let data = if colour {
        samples
            .chunks_exact(3)
            .map(|p| luma(p[0], p[1], p[2]))
            .collect()
    } else {
        samples
    };
    GrayImage::from_vec(w, h, data).ok_or_else(|| "PNM size mismatch".into())
}

/// Writes an 8-bit gray PNG (samples rounded and clamped to 0–255).
pub fn write_png_gray(path: &Path, img: &GrayImage) -> Result<(), InputError> {
    let err = |e: &dyn fmt::Display| InputError::new(path, format!("cannot write PNG: {e}"));
    let file = std::fs::File::create(path).map_err(|e| err(&e))?;
    let mut enc = png::Encoder::new(
        std::io::BufWriter::new(file),
        img.width as u32,
        img.height as u32,
    );
    enc.set_color(png::ColorType::Grayscale);
    enc.set_depth(png::BitDepth::Eight);
    let mut wr = enc.write_header().map_err(|e| err(&e))?;
    wr.write_image_data(&img.to_u8()).map_err(|e| err(&e))?;
    wr.finish().map_err(|e| err(&e))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(name: &str) -> PathBuf {
        std::env::temp_dir().join(format!("dynservo-motion-io-{}-{name}", std::process::id()))
    }

    #[test]
    fn png_round_trip_and_pgm_variants() {
        let mut img = GrayImage::new(5, 3);
        for (k, v) in img.data.iter_mut().enumerate() {
            *v = (k * 17) as f32;
        }
        let p = tmp("a.png");
        write_png_gray(&p, &img).unwrap();
        assert_eq!(read_gray(&p).unwrap(), img);
        std::fs::remove_file(&p).ok();
        // Binary PGM with a comment, ASCII PGM, ASCII PPM (colour → luma).
        let mut p5 = b"P5\n# c\n2 2\n255\n".to_vec();
        p5.extend([0u8, 10, 200, 255]);
        assert_eq!(
            decode_gray(&p5).unwrap().data,
            vec![0.0, 10.0, 200.0, 255.0]
        );
        let p2 = b"P2 2 1 15\n0 15\n";
        assert_eq!(decode_gray(p2).unwrap().data, vec![0.0, 255.0]);
        let p3 = b"P3 1 1 255\n255 0 0\n";
        assert!((decode_gray(p3).unwrap().data[0] - 0.299 * 255.0).abs() < 1e-3);
    }

    #[test]
    fn bad_files_are_clear_errors() {
        let missing = Path::new("/nonexistent/frame.png");
        let e = read_gray(missing).unwrap_err();
        assert!(
            e.to_string().contains("/nonexistent/frame.png") && e.message.contains("cannot read")
        );
        assert!(decode_gray(b"GIF89a....")
            .unwrap_err()
            .contains("unsupported"));
        assert!(decode_gray(b"P5 4 4 255\n\x00\x01")
            .unwrap_err()
            .contains("truncated"));
        assert!(decode_gray(b"\x89PNG\r\n\x1a\nbroken")
            .unwrap_err()
            .contains("invalid PNG"));
        assert!(decode_gray(b"P2 0 3 255\n").is_err());
        // Headers claiming more than MAX_PIXELS are refused before any
        // allocation; at the limit the raster is merely missing.
        for big in [&b"P5 60000 60000 255\n"[..], b"P2 4097 4096 255\n"] {
            let e = decode_gray(big).unwrap_err();
            assert!(e.contains("too large") && e.contains("16777216"), "{e}");
        }
        let e = decode_gray(b"P5 4096 4096 255\n").unwrap_err();
        assert!(e.contains("truncated"), "{e}");
    }
}
