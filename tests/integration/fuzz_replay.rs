//! Replays the fuzzers' findings and seeds on stable: every file of
//! `tests/fuzz_regressions/<target>/` and of `fuzz/seeds/<target>/` goes
//! through the harness the fuzz target runs (`dynservo::fuzzing`), which
//! panics on a broken invariant, as the library would on a bug. See
//! `docs/RELIABILITY.md`, "Fuzzing".

use dynservo::fuzzing;
use std::path::{Path, PathBuf};

/// The files of `dir` (relative to the crate root), sorted; an absent
/// directory has none.
fn files(dir: &str) -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join(dir);
    let mut out: Vec<PathBuf> = match std::fs::read_dir(&dir) {
        Ok(rd) => rd
            .map(|e| e.unwrap().path())
            .filter(|p| p.is_file())
            .collect(),
        Err(_) => Vec::new(),
    };
    out.sort();
    out
}

/// Runs `harness` on every regression input and seed of `target`; returns
/// how many inputs were replayed.
fn replay<T>(target: &str, harness: impl Fn(&[u8]) -> T) -> usize {
    let inputs: Vec<PathBuf> = files(&format!("tests/fuzz_regressions/{target}"))
        .into_iter()
        .chain(files(&format!("fuzz/seeds/{target}")))
        .collect();
    for p in &inputs {
        let bytes = std::fs::read(p).unwrap();
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            harness(&bytes);
        }));
        assert!(r.is_ok(), "{target}: {} panicked", p.display());
    }
    inputs.len()
}

#[test]
fn scenario_inputs_replay() {
    assert!(replay("scenario", fuzzing::scenario) > 0);
    // Every seed of scenarios/ validates.
    for p in files("fuzz/seeds/scenario") {
        let r = fuzzing::scenario(&std::fs::read(&p).unwrap()).unwrap();
        assert!(r.is_ok(), "{}: {}", p.display(), r.unwrap_err());
    }
}

#[test]
fn urdf_inputs_replay() {
    assert!(replay("urdf", fuzzing::urdf) > 0);
    let afma6 = std::fs::read("assets/afma6.urdf").unwrap();
    let out = fuzzing::urdf(&afma6).unwrap();
    assert!(out.model.is_ok(), "{:?}", out.model.unwrap_err());
}

#[test]
fn estimate_inputs_replay() {
    assert!(replay("estimate", fuzzing::estimate) > 0);
    let seed = std::fs::read("fuzz/seeds/estimate/png-affine").unwrap();
    let r = fuzzing::estimate(&seed).unwrap().unwrap();
    assert_eq!(r.status, "ok", "{r:?}");
}

/// CRC-32 of PNG chunks (ISO 3309).
fn crc32(bytes: &[u8]) -> u32 {
    let mut c = !0u32;
    for &b in bytes {
        c ^= u32::from(b);
        for _ in 0..8 {
            c = if c & 1 != 0 {
                0xEDB8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
    }
    !c
}

/// A PNG of 8-bit RGBA claiming `w × h` pixels, whose only image data is
/// an empty zlib stream (22 bytes of file per 14 GB claimed).
fn png_bomb(w: u32, h: u32) -> Vec<u8> {
    let mut out = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut chunk = |kind: &[u8], data: &[u8]| {
        out.extend((data.len() as u32).to_be_bytes());
        let mut body = kind.to_vec();
        body.extend(data);
        out.extend(&body);
        out.extend(crc32(&body).to_be_bytes());
    };
    let mut ihdr = w.to_be_bytes().to_vec();
    ihdr.extend(h.to_be_bytes());
    ihdr.extend([8, 6, 0, 0, 0]);
    chunk(b"IHDR", &ihdr);
    chunk(b"IDAT", &[0x78, 0x9c, 0x03, 0x00, 0x00, 0x00, 0x00, 0x01]);
    chunk(b"IEND", &[]);
    out
}

#[test]
fn decompression_bombs_are_refused_before_allocating() {
    // A PNG (IHDR, an empty IDAT) claiming 60000 × 60000 RGBA pixels,
    // and PNM headers claiming as much: each an error naming the limit.
    let png = png_bomb(60000, 60000);
    for bytes in [
        png.as_slice(),
        b"P5 60000 60000 255\n",
        b"P2 60000 60000 255\n0 0",
        b"P6 4097 4096 65535\n",
    ] {
        let e = dynservo::motion::io::decode_gray(bytes).unwrap_err();
        assert!(e.contains("too large"), "{e}");
        let input = fuzzing::join_estimate_input(1, None, bytes, bytes);
        assert!(fuzzing::estimate(&input).unwrap().is_err());
    }
}

#[test]
fn rrd_inputs_replay() {
    assert!(replay("rrd", fuzzing::rrd) > 0);
    // Each finding is a bad recording, told as such; the seed recording
    // reads whole.
    for p in files("tests/fuzz_regressions/rrd") {
        let e = fuzzing::rrd(&std::fs::read(&p).unwrap()).unwrap_err();
        assert!(
            e.to_string().starts_with("fuzz.rrd: "),
            "{}: {e}",
            p.display()
        );
    }
    let seed = std::fs::read("fuzz/seeds/rrd/tiny-vel22.rrd").unwrap();
    assert_eq!(fuzzing::rrd(&seed).unwrap().iterations, 2);
}

#[test]
fn sweep_inputs_replay() {
    assert!(replay("sweep", fuzzing::sweep) >= 3);
    // The built-in sweeps (the seeds) expand.
    for p in files("fuzz/seeds/sweep") {
        let r = fuzzing::sweep(&std::fs::read(&p).unwrap()).unwrap();
        assert!(r.is_ok(), "{}: {}", p.display(), r.unwrap_err());
    }
}
