//! Reading a recording back with rerun's own decoder (`re_log_encoding`).
//!
//! Used by `dynservo inspect` and by the tests that check a figure from the
//! `.rrd` a run wrote.

use re_log_encoding::Decoder;
use rerun::external::re_log_types::{LogMsg, TimelineName};
use rerun::log::Chunk;
use std::cell::Cell;
use std::collections::{BTreeMap, BTreeSet};
use std::fmt;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::panic::AssertUnwindSafe;
use std::path::{Path, PathBuf};
use std::sync::Once;

/// What a recording holds.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Inspection {
    /// Every entity path with data in the recording store (not the blueprint).
    pub entities: BTreeSet<String>,
    /// Scalar series on the `iteration` timeline: entity path → `(iteration, value)`, sorted.
    pub series: BTreeMap<String, Vec<(i64, f64)>>,
    /// Simulated time (seconds, the `sim_time` timeline) of each iteration,
    /// from the per-iteration `plots/task/norm` series.
    pub sim_time: BTreeMap<i64, f64>,
    /// Number of iterations: the points of the per-iteration `plots/task/norm` series.
    pub iterations: usize,
    /// Number of log messages decoded (every store, blueprint included).
    pub messages: usize,
}

impl Inspection {
    /// The series of an entity, if any.
    pub fn series(&self, path: &str) -> Option<&[(i64, f64)]> {
        self.series.get(path).map(Vec::as_slice)
    }

    /// The last logged angle between translation and optical axis, degrees.
    pub fn final_angle_deg(&self) -> Option<f64> {
        self.series("plots/angle/deg")?.last().map(|p| p.1)
    }

    /// Sorts the series and counts the iterations once every message is in.
    fn finish(&mut self) {
        for s in self.series.values_mut() {
            s.sort_by_key(|p| p.0);
        }
        self.iterations = self.series("plots/task/norm").map_or(0, <[_]>::len);
    }
}

impl fmt::Display for Inspection {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "iterations: {}", self.iterations)?;
        writeln!(f, "messages: {}", self.messages)?;
        match self.final_angle_deg() {
            Some(a) => writeln!(f, "final angle: {a:.4}°")?,
            None => writeln!(f, "final angle: (no plots/angle/deg series)")?,
        }
        writeln!(f, "entities ({}):", self.entities.len())?;
        for e in &self.entities {
            match self.series.get(e) {
                Some(s) => writeln!(f, "  {e}  ({} points)", s.len())?,
                None => writeln!(f, "  {e}")?,
            }
        }
        Ok(())
    }
}

/// Why a recording could not be read (`dynservo inspect` exits with status
/// 2 on each). Every message names the file.
#[derive(Debug, Clone, PartialEq)]
pub enum InspectError {
    /// The file could not be opened or read (missing, a directory, no
    /// permission).
    Io {
        /// The file.
        path: PathBuf,
        /// The system's message.
        message: String,
    },
    /// The file is empty (0 bytes).
    Empty {
        /// The file.
        path: PathBuf,
    },
    /// The file does not start like a Rerun recording.
    NotRrd {
        /// The file.
        path: PathBuf,
        /// What was found instead.
        reason: String,
    },
    /// The file is a recording cut short: its last message is incomplete or
    /// its end-of-stream marker is missing. `partial` is what could be read.
    Truncated {
        /// The file.
        path: PathBuf,
        /// Entities, series, iterations and messages read before the cut.
        partial: Box<Inspection>,
        /// Bytes decoded (the rest is an incomplete message).
        bytes_decoded: u64,
        /// Size of the file, bytes.
        file_len: u64,
    },
    /// The file is a recording but a message in it cannot be decoded.
    /// `partial` is what could be read before it.
    Corrupt {
        /// The file.
        path: PathBuf,
        /// Everything read before the bad message.
        partial: Box<Inspection>,
        /// The decoder's message.
        reason: String,
    },
}

impl InspectError {
    /// The file the error is about.
    pub fn path(&self) -> &Path {
        match self {
            InspectError::Io { path, .. }
            | InspectError::Empty { path }
            | InspectError::NotRrd { path, .. }
            | InspectError::Truncated { path, .. }
            | InspectError::Corrupt { path, .. } => path,
        }
    }

    /// What could be read before the error (truncated or corrupt recordings).
    pub fn partial(&self) -> Option<&Inspection> {
        match self {
            InspectError::Truncated { partial, .. } | InspectError::Corrupt { partial, .. } => {
                Some(partial)
            }
            _ => None,
        }
    }

    /// The message without the file name.
    pub fn message(&self) -> String {
        let read = |p: &Inspection| {
            format!(
                "read {} messages, {} entities, {} iterations",
                p.messages,
                p.entities.len(),
                p.iterations
            )
        };
        match self {
            InspectError::Io { message, .. } => format!("cannot read recording: {message}"),
            InspectError::Empty { .. } => "empty file (0 bytes), not a recording".into(),
            InspectError::NotRrd { reason, .. } => {
                format!("not a Rerun recording (.rrd): {reason}")
            }
            InspectError::Truncated {
                partial,
                bytes_decoded,
                file_len,
                ..
            } => format!(
                "truncated recording: {} of {file_len} bytes decoded, {} (the end of the stream is missing)",
                bytes_decoded,
                read(partial)
            ),
            InspectError::Corrupt {
                partial, reason, ..
            } => format!("corrupt recording: {reason} (after {})", read(partial)),
        }
    }
}

impl fmt::Display for InspectError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.path().display(), self.message())
    }
}

impl std::error::Error for InspectError {}

/// Checks the first bytes of a file for the Rerun stream header's magic
/// (`RRF2`, or the older `RRF0`, `RRF1`). `Ok(false)`: the file is a prefix
/// of the magic (a recording cut within its first bytes).
fn check_magic(path: &Path, head: &[u8]) -> Result<bool, InspectError> {
    let magics =
        std::iter::once(&re_log_encoding::RRD_FOURCC).chain(re_log_encoding::OLD_RRD_FOURCC);
    let n = head.len().min(4);
    if !magics.clone().any(|m| m[..n] == head[..n]) {
        let shown: String = head[..n]
            .iter()
            .map(|&b| {
                if b.is_ascii_graphic() {
                    (b as char).to_string()
                } else {
                    format!("\\x{b:02x}")
                }
            })
            .collect();
        return Err(InspectError::NotRrd {
            path: path.to_path_buf(),
            reason: format!("it starts with `{shown}`, not with the magic bytes `RRF2`"),
        });
    }
    Ok(n == 4)
}

/// Decodes a `.rrd` file. A missing or unreadable file, an empty one, one
/// that is not a recording, and a recording cut short or corrupt are each a
/// distinct [`InspectError`]; the last two carry what could be read. The
/// stream itself is decoded as by [`read_bytes`].
pub fn read(path: &Path) -> Result<Inspection, InspectError> {
    let io = |e: std::io::Error| InspectError::Io {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    let mut file = std::fs::File::open(path).map_err(io)?;
    let meta = file.metadata().map_err(io)?;
    if meta.is_dir() {
        return Err(InspectError::Io {
            path: path.to_path_buf(),
            message: "is a directory".into(),
        });
    }
    let mut head = [0u8; 4];
    let n = file.read(&mut head).map_err(io)?;
    file.seek(SeekFrom::Start(0)).map_err(io)?;
    decode(BufReader::new(file), &head[..n], meta.len(), path)
}

/// Decodes a recording held in memory; `name` stands for the file in the
/// errors. Tells the same cases apart as [`read`] (which decodes through
/// the same code), except that bytes in memory cannot fail to be read.
pub fn read_bytes(bytes: &[u8], name: &str) -> Result<Inspection, InspectError> {
    let head = &bytes[..bytes.len().min(4)];
    decode(
        std::io::Cursor::new(bytes),
        head,
        bytes.len() as u64,
        Path::new(name),
    )
}

/// Runs `f`, turning a panic inside it into `Err` with the panic's message,
/// printed nowhere. rerun's decoder, and the arrow IPC reader under it,
/// panic on some malformed messages (e.g. a buffer whose offset lies past
/// the end of its body, found by fuzzing: `tests/fuzz_regressions/rrd/`),
/// where a bad file must be a [`InspectError::Corrupt`] instead.
fn without_panic<T>(f: impl FnOnce() -> T) -> Result<T, String> {
    thread_local! {
        static QUIET: Cell<bool> = const { Cell::new(false) };
    }
    static HOOK: Once = Once::new();
    // One hook, installed once in front of the one in place, that keeps
    // quiet about the panics caught here and passes on every other.
    HOOK.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if !QUIET.with(Cell::get) {
                previous(info);
            }
        }));
    });
    let was = QUIET.with(|q| q.replace(true));
    let r = std::panic::catch_unwind(AssertUnwindSafe(f));
    QUIET.with(|q| q.set(was));
    r.map_err(|payload| {
        let text = payload
            .downcast_ref::<String>()
            .cloned()
            .or_else(|| payload.downcast_ref::<&str>().map(|s| s.to_string()))
            .unwrap_or_else(|| "no message".into());
        format!("the decoder failed on a malformed message ({text})")
    })
}

/// The offset of the first message header that claims more bytes than the
/// whole file has, if any. rerun's decoder allocates the length a message
/// header claims before it reads the message, so one such header (e.g. a
/// length of 0x6000000000000076 bytes, found by fuzzing:
/// `tests/fuzz_regressions/rrd/`) would make it allocate exabytes and
/// abort. This walks the stream's framing as the decoder does (stream
/// header, message headers and payloads, the footer after an end message,
/// concatenated streams), along the path where every message decodes; past
/// the first one that does not, the decoder has stopped anyway.
fn first_oversized_message<R: Read + Seek>(
    r: &mut R,
    file_len: u64,
) -> std::io::Result<Option<u64>> {
    use re_log_encoding::{Decodable, MessageHeader, MessageKind, StreamFooter, StreamHeader};
    let mut read_at = |pos: u64, n: usize| -> std::io::Result<Option<Vec<u8>>> {
        if file_len.saturating_sub(pos) < n as u64 {
            return Ok(None);
        }
        r.seek(SeekFrom::Start(pos))?;
        let mut buf = vec![0; n];
        r.read_exact(&mut buf)?;
        Ok(Some(buf))
    };
    let mut pos = 0u64;
    'streams: loop {
        let Some(h) = read_at(pos, StreamHeader::ENCODED_SIZE_BYTES)? else {
            return Ok(None);
        };
        if StreamHeader::from_rrd_bytes(&h)
            .and_then(StreamHeader::to_version_and_options)
            .is_err()
        {
            return Ok(None);
        }
        pos += StreamHeader::ENCODED_SIZE_BYTES as u64;
        loop {
            let Some(m) = read_at(pos, MessageHeader::ENCODED_SIZE_BYTES)? else {
                return Ok(None);
            };
            // Not a message header: the decoder looks for a stream header
            // at the same place (streams may be concatenated).
            let Ok(header) = MessageHeader::from_rrd_bytes(&m) else {
                continue 'streams;
            };
            if header.len > file_len {
                return Ok(Some(pos));
            }
            // No overflow: `pos` and `header.len` are at most `file_len`.
            pos += MessageHeader::ENCODED_SIZE_BYTES as u64 + header.len;
            if header.kind == MessageKind::End {
                let Some(f) = read_at(pos, StreamFooter::ENCODED_SIZE_BYTES)? else {
                    return Ok(None);
                };
                if StreamFooter::from_rrd_bytes(&f).is_err() {
                    return Ok(None);
                }
                pos += StreamFooter::ENCODED_SIZE_BYTES as u64;
                continue 'streams;
            }
        }
    }
}

/// The first transport-level message of `reader`
/// that claims more memory than it can fill: its offset and what it
/// claims. rerun's decoder sizes buffers from the lengths a message claims
/// before it reads them: the uncompressed size of an LZ4 payload, and in
/// the Arrow IPC stream inside it the lengths of each message's metadata
/// and body (up to 2 GiB each, filled with zeros first; found by fuzzing,
/// `tests/fuzz_regressions/rrd/`). A payload is checked here, where its
/// protobuf has been read (at most the file's size) and nothing else.
fn first_oversized_payload<R: std::io::BufRead>(reader: R) -> Option<(u64, String)> {
    use re_protos::log_msg::v1alpha1::log_msg::Msg;
    let mut it = re_log_encoding::DecoderTransport::decode_lazy(reader);
    loop {
        let start = it.num_bytes_processed();
        let msg = match without_panic(|| it.next()) {
            Ok(Some(Ok(m))) => m,
            // The decoder stops here too.
            _ => return None,
        };
        if let Msg::ArrowMsg(a) = msg {
            if let Err(reason) = check_arrow_payload(&a) {
                return Some((start, reason));
            }
        }
    }
}

/// Checks that the sizes an Arrow message's payload claims fit in it (see
/// [`first_oversized_payload`]); other faults are left to the decoder.
fn check_arrow_payload(a: &re_protos::log_msg::v1alpha1::ArrowMsg) -> Result<(), String> {
    use re_protos::common::v1alpha1::Compression;
    let payload: &[u8] = &a.payload;
    let decompressed;
    let ipc = if a.compression() == Compression::Lz4 {
        // An LZ4 block expands at most 255-fold.
        let bound = payload.len().saturating_mul(255).saturating_add(16);
        let n = usize::try_from(a.uncompressed_size).unwrap_or(usize::MAX);
        if n > bound {
            return Err(format!(
                "an LZ4 payload of {} bytes claims {} bytes uncompressed",
                payload.len(),
                a.uncompressed_size
            ));
        }
        let mut buf = vec![0; n];
        if re_log_encoding::external::lz4_flex::block::decompress_into(payload, &mut buf).is_err() {
            return Ok(());
        }
        decompressed = buf;
        decompressed.as_slice()
    } else {
        payload
    };
    check_ipc_lengths(ipc)
}

/// Walks an Arrow IPC stream as arrow's `StreamReader` reads it
/// (`[0xFFFFFFFF] length metadata body`, until a zero length or the end)
/// and refuses a metadata or body length past the end of the stream.
fn check_ipc_lengths(ipc: &[u8]) -> Result<(), String> {
    let mut rest = ipc;
    let too_long = |what: &str, n: i64, left: usize| {
        Err(format!(
            "an Arrow IPC message claims {n} bytes of {what}, {left} are left"
        ))
    };
    loop {
        let Some((word, after)) = rest.split_first_chunk::<4>() else {
            return Ok(());
        };
        rest = after;
        let mut len = *word;
        if len == [0xff; 4] {
            let Some((word, after)) = rest.split_first_chunk::<4>() else {
                return Ok(());
            };
            rest = after;
            len = *word;
        }
        // Zero ends the stream; arrow refuses a negative length itself.
        let Ok(meta_len) = usize::try_from(i32::from_le_bytes(len)) else {
            return Ok(());
        };
        if meta_len == 0 {
            return Ok(());
        }
        if meta_len > rest.len() {
            return too_long("metadata", meta_len as i64, rest.len());
        }
        let (meta, after) = rest.split_at(meta_len);
        let Ok(message) = rerun::external::arrow::ipc::root_as_message(meta) else {
            return Ok(());
        };
        let body = message.bodyLength();
        match usize::try_from(body) {
            Ok(b) if b <= after.len() => rest = &after[b..],
            _ => return too_long("body", body, after.len()),
        }
    }
}

/// Decodes the recording `reader` (`head`: its first bytes, at most 4;
/// `file_len`: its size in bytes), named `path` in the errors. Neither a
/// panic of rerun's decoder ([`without_panic`]) nor a message claiming more
/// bytes than the file has ([`first_oversized_message`]) or than its
/// payload has ([`first_oversized_payload`]) gets through.
fn decode<R: std::io::BufRead + Seek>(
    mut reader: R,
    head: &[u8],
    file_len: u64,
    path: &Path,
) -> Result<Inspection, InspectError> {
    if file_len == 0 {
        return Err(InspectError::Empty {
            path: path.to_path_buf(),
        });
    }
    let truncated = |partial: Inspection, bytes_decoded: u64| InspectError::Truncated {
        path: path.to_path_buf(),
        partial: Box::new(partial),
        bytes_decoded,
        file_len,
    };
    if !check_magic(path, head)? {
        return Err(truncated(Inspection::default(), 0));
    }
    let io = |e: std::io::Error| InspectError::Io {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    // The decoder reads up to the first message claiming more bytes than
    // the file has: what follows reads as a truncated recording.
    let mut readable = first_oversized_message(&mut reader, file_len)
        .map_err(io)?
        .unwrap_or(file_len);
    // Nor past the first message whose payload claims more than it has:
    // what comes before it is read, and the file is corrupt.
    reader.seek(SeekFrom::Start(0)).map_err(io)?;
    let oversized = first_oversized_payload((&mut reader).take(readable));
    if let Some((at, _)) = &oversized {
        readable = *at;
    }
    reader.seek(SeekFrom::Start(0)).map_err(io)?;
    let reader = reader.take(readable);
    let mut decoder = without_panic(|| Decoder::<LogMsg>::decode_eager(reader))
        .and_then(|d| d.map_err(|e| e.to_string()))
        .map_err(|reason| InspectError::NotRrd {
            path: path.to_path_buf(),
            reason,
        })?;
    let mut out = Inspection::default();
    let corrupt = |mut partial: Inspection, reason: String| {
        partial.finish();
        InspectError::Corrupt {
            path: path.to_path_buf(),
            partial: Box::new(partial),
            reason,
        }
    };
    loop {
        let msg = match without_panic(|| decoder.next()) {
            Ok(None) => break,
            Ok(Some(Ok(m))) => m,
            Ok(Some(Err(e))) => return Err(corrupt(out, e.to_string())),
            Err(reason) => return Err(corrupt(out, reason)),
        };
        out.messages += 1;
        match without_panic(|| add_message(&mut out, msg)) {
            Ok(Ok(())) => {}
            Ok(Err(reason)) | Err(reason) => return Err(corrupt(out, reason)),
        }
    }
    if let Some((_, reason)) = oversized {
        return Err(corrupt(out, reason));
    }
    out.finish();
    // The decoder stops silently at the end of the input: bytes left over
    // are an incomplete message, and a stream without its footer (written
    // by the encoder when the recording is closed) was cut at a message
    // boundary.
    let decoded = decoder.num_bytes_processed();
    let has_footer =
        without_panic(|| decoder.rrd_manifests().is_ok_and(|m| !m.is_empty())).unwrap_or(false);
    if decoded < file_len || !has_footer {
        return Err(truncated(out, decoded));
    }
    Ok(out)
}

/// Adds what one decoded message holds to `out`: the entity of a recording
/// chunk and its scalar series on the `iteration` timeline.
fn add_message(out: &mut Inspection, msg: LogMsg) -> Result<(), String> {
    let LogMsg::ArrowMsg(store, arrow) = msg else {
        return Ok(());
    };
    if !store.is_recording() {
        return Ok(());
    }
    let chunk = Chunk::from_arrow_msg(&arrow).map_err(|e| format!("bad chunk: {e}"))?;
    let entity = chunk.entity_path().to_string();
    let entity = entity.trim_start_matches('/').to_string();
    if entity.starts_with("__") {
        return Ok(());
    }
    out.entities.insert(entity.clone());
    if chunk.is_static() {
        return Ok(());
    }
    let scalar = rerun::Scalars::descriptor_scalars().component;
    let times: Vec<i64> = chunk
        .iter_component_indices(TimelineName::from("iteration"), scalar)
        .map(|(t, _)| t.as_i64())
        .collect();
    let values: Vec<f64> = chunk
        .iter_slices::<f64>(scalar)
        .map(|s| s.first().copied().unwrap_or(f64::NAN))
        .collect();
    if !times.is_empty() {
        if entity == "plots/task/norm" {
            let secs = chunk
                .iter_component_indices(TimelineName::from("sim_time"), scalar)
                .map(|(t, _)| t.as_i64() as f64 * 1e-9);
            out.sim_time.extend(times.iter().copied().zip(secs));
        }
        let s = out.series.entry(entity).or_default();
        s.extend(times.into_iter().zip(values));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run::{run_scenario, RunOptions};

    fn tmpdir(name: &str) -> PathBuf {
        let d =
            std::env::temp_dir().join(format!("dynservo-inspect-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    /// Writes the recording of the kinematic `paper-fig7-foe` into `dir`.
    fn recording(dir: &Path) -> PathBuf {
        let loaded = crate::scenario::load("paper-fig7-foe").unwrap();
        let out = dir.join("fig7.rrd");
        let opts = RunOptions {
            out: Some(out.clone()),
            ..RunOptions::default()
        };
        run_scenario(&loaded, &opts, |_| {}).unwrap();
        out
    }

    #[test]
    fn empty_missing_and_foreign_files_are_told_apart() {
        let d = tmpdir("kinds");
        let empty = d.join("empty.rrd");
        std::fs::write(&empty, b"").unwrap();
        let e = read(&empty).unwrap_err();
        assert!(matches!(e, InspectError::Empty { .. }), "{e:?}");
        assert!(e.to_string().contains("empty.rrd") && e.to_string().contains("empty file"));
        let missing = d.join("missing.rrd");
        let e = read(&missing).unwrap_err();
        assert!(matches!(e, InspectError::Io { .. }), "{e:?}");
        assert!(e.to_string().contains("missing.rrd") && e.to_string().contains("cannot read"));
        let e = read(&d).unwrap_err();
        assert!(matches!(e, InspectError::Io { .. }), "{e:?}");
        for (name, bytes) in [
            ("scenario.toml", &b"[scenario]\nname = \"x\"\n"[..]),
            ("x.png", &b"\x89PNG\r\n\x1a\n"[..]),
            ("one", &b"x"[..]),
        ] {
            let p = d.join(name);
            std::fs::write(&p, bytes).unwrap();
            let e = read(&p).unwrap_err();
            assert!(matches!(e, InspectError::NotRrd { .. }), "{name}: {e:?}");
            assert!(
                e.to_string().contains(name) && e.to_string().contains("not a Rerun recording")
            );
        }
        // Right magic, garbage after it: not a stream header.
        let p = d.join("magic.rrd");
        std::fs::write(&p, b"RRF2 this is not a stream header at all").unwrap();
        let e = read(&p).unwrap_err();
        assert!(
            matches!(
                e,
                InspectError::NotRrd { .. } | InspectError::Corrupt { .. }
            ),
            "{e:?}"
        );
        std::fs::remove_dir_all(&d).ok();
    }

    #[test]
    fn truncated_recordings_report_what_was_read() {
        let d = tmpdir("truncated");
        let full_path = recording(&d);
        let bytes = std::fs::read(&full_path).unwrap();
        let full = read(&full_path).unwrap();
        assert_eq!(full.iterations, 100);
        // The same bytes in memory read the same.
        assert_eq!(read_bytes(&bytes, "mem.rrd").unwrap(), full);
        let e = read_bytes(&bytes[..bytes.len() / 2], "mem.rrd").unwrap_err();
        assert!(matches!(e, InspectError::Truncated { .. }), "{e:?}");
        assert!(e.to_string().starts_with("mem.rrd: truncated"), "{e}");
        let e = read_bytes(b"", "mem.rrd").unwrap_err();
        assert!(matches!(e, InspectError::Empty { .. }), "{e:?}");
        let p = d.join("cut.rrd");
        let cut_read = |cut: usize| {
            std::fs::write(&p, &bytes[..cut]).unwrap();
            let e = read(&p).unwrap_err();
            let InspectError::Truncated {
                partial,
                bytes_decoded,
                file_len,
                ..
            } = &e
            else {
                panic!("cut at {cut}: {e:?}");
            };
            assert_eq!(*file_len, cut as u64);
            assert!(*bytes_decoded <= cut as u64, "cut at {cut}: {e}");
            assert!(partial.messages <= full.messages, "cut at {cut}");
            assert!(partial.iterations <= full.iterations, "cut at {cut}");
            let msg = e.to_string();
            assert!(
                msg.contains("cut.rrd") && msg.contains("truncated recording"),
                "{msg}"
            );
            (partial.as_ref().clone(), *bytes_decoded)
        };
        // Within the magic, within the stream header, within the first
        // message, and one byte short of the end (inside the footer).
        for cut in [2, 12, 100, bytes.len() - 1] {
            cut_read(cut);
        }
        // Cut inside a message (the largest fraction of the file, from 60%
        // down, that falls before the footer's manifest): what came before
        // it is read.
        let (partial, decoded) = [60, 50, 40, 30, 20]
            .iter()
            .map(|pct| cut_read(bytes.len() * pct / 100))
            .find(|(p, _)| p.messages < full.messages)
            .expect("a cut inside the messages");
        assert!(
            partial.messages > 0,
            "{} of {} messages",
            partial.messages,
            full.messages
        );
        assert!(!partial.entities.is_empty() && partial.entities.is_subset(&full.entities));
        // Cut exactly after the last whole message: no bytes left over, but
        // the end-of-stream marker is missing.
        let (at_boundary, decoded_again) = cut_read(decoded as usize);
        assert_eq!(decoded_again, decoded);
        assert_eq!(at_boundary, partial);
        std::fs::remove_dir_all(&d).ok();
    }
}
