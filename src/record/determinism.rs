//! Deterministic recordings: the same scenario gives a byte-identical `.rrd`.
//!
//! The Rerun SDK stamps a recording with values that change on every run:
//!
//! * every row and every chunk carries a TUID (`RowId`, `ChunkId`): wall
//!   clock plus a random increment, and `re_tuid` takes no seed;
//! * the blueprint is a store of its own with a random id, and its
//!   containers and views are named by random UUIDs (in their entity paths,
//!   in the containers' contents and in the viewport's root container);
//! * the blueprint's rows carry the wall-clock `log_time` timeline;
//! * the file's footer lists one manifest per store in `HashMap` order,
//!   and each manifest's schema lists its columns in `HashMap` order.
//!
//! [`canonical_rrd`] reads a finished recording back with rerun's decoder and
//! writes every message again, in a canonical order, with those values
//! replaced by ones that depend only on what was logged:
//!
//! * ids: all original TUIDs (row ids and store-info ids) are sorted and the
//!   one of rank `r` becomes `Tuid(ID_BASE_NANOS, r + 1)`, which keeps their
//!   order (the order of the log calls, so "latest" still means latest);
//!   chunks are put in canonical order (store, then first row) and numbered
//!   the same way;
//! * the blueprint store becomes `RECORDING_ID-blueprint` (the activation
//!   command follows), its UUIDs are renumbered in the order they were first
//!   logged, and wall-clock timelines (`log_time`, `log_tick`) are dropped
//!   from every chunk that has another timeline (the recording itself is
//!   written without them, see [`super::Recorder::create`]);
//! * the footer's manifests are sorted by store and their schemas' columns
//!   by name (both orders are unspecified by the format; the schema's
//!   checksum is computed on the sorted columns anyway).
//!
//! Chunk boundaries are not touched here: they are a pure function of the
//! logged data as long as the batcher does not flush on a timer, which is
//! how [`super::Recorder::create`] configures a file-only recording.
//!
//! The whole recording is held in memory while it is rewritten (the built-in
//! scenarios write at most a few megabytes).

use re_log_encoding::{Decodable as _, Decoder, Encodable as _, Encoder, EncodingOptions};
use rerun::external::arrow::array::{
    Array, ArrayRef, AsArray as _, FixedSizeBinaryArray, FixedSizeListArray, ListArray,
    StringArray, StructArray, UInt8Array,
};
use rerun::external::arrow::datatypes::{DataType, UInt8Type};
use rerun::external::re_log_types::{
    BlueprintActivationCommand, EntityPath, EntityPathPart, LogMsg, SetStoreInfo, StoreId,
    StoreKind,
};
use rerun::external::re_tuid::Tuid;
use rerun::log::{Chunk, ChunkId, RowId};
use rerun::TimelineName;
use std::collections::BTreeMap;
use std::io::BufReader;
use std::path::Path;
use std::sync::Arc;

/// The time part of every rewritten row and chunk id: the epoch, like the
/// recording's fixed start time. The increment part is the rank, from 1.
const ID_BASE_NANOS: u64 = 0;

/// The recording id of the blueprint store of recording `recording_id`.
pub(crate) fn blueprint_id(recording_id: &str) -> String {
    format!("{recording_id}-blueprint")
}

/// Reads the recording at `path` and returns it re-encoded canonically (see
/// the module doc). `recording_id` names the blueprint store. Fails, with a
/// message, on a file rerun cannot decode or a chunk it cannot rebuild.
pub(crate) fn canonical_rrd(path: &Path, recording_id: &str) -> Result<Vec<u8>, String> {
    canonical_rrd_from(read_messages(path)?, recording_id)
}

/// The canonical encoding of a recording's messages (as a memory sink
/// holds them); see [`canonical_rrd`].
pub(crate) fn canonical_rrd_from(
    messages: Vec<LogMsg>,
    recording_id: &str,
) -> Result<Vec<u8>, String> {
    let messages = canonical_messages(messages, recording_id)?;
    let mut encoder = Encoder::new_eager(
        rerun::external::re_build_info::CrateVersion::LOCAL,
        EncodingOptions::PROTOBUF_COMPRESSED,
        Vec::new(),
    )
    .map_err(|e| format!("cannot encode: {e}"))?;
    for m in &messages {
        encoder
            .append(m)
            .map_err(|e| format!("cannot encode: {e}"))?;
    }
    encoder
        .finish()
        .map_err(|e| format!("cannot encode: {e}"))?;
    let mut bytes = encoder
        .into_inner()
        .map_err(|e| format!("cannot encode: {e}"))?;
    canonical_footer(&mut bytes)?;
    Ok(bytes)
}

fn read_messages(path: &Path) -> Result<Vec<LogMsg>, String> {
    let file = std::fs::File::open(path).map_err(|e| format!("cannot read back: {e}"))?;
    let decoder = Decoder::<LogMsg>::decode_eager(BufReader::new(file))
        .map_err(|e| format!("cannot decode: {e}"))?;
    decoder
        .map(|m| m.map_err(|e| format!("cannot decode: {e}")))
        .collect()
}

/// Dense, order-preserving renumbering of TUIDs.
struct IdMap(Vec<u128>);

impl IdMap {
    fn new(mut ids: Vec<u128>) -> Self {
        ids.sort_unstable();
        ids.dedup();
        Self(ids)
    }

    fn map(&self, t: Tuid) -> Tuid {
        // Every id was collected first: the search cannot miss; `unwrap_or_else`
        // keeps the rank a miss would have, which also preserves the order.
        let rank = self
            .0
            .binary_search(&t.as_u128())
            .unwrap_or_else(|insert_at| insert_at);
        Tuid::from_nanos_and_inc(ID_BASE_NANOS, rank as u64 + 1)
    }
}

/// One decoded chunk, with the store it belongs to.
struct StoreChunk {
    store: StoreId,
    chunk: Chunk,
}

/// A chunk's first (original) row id, for the canonical order.
fn first_row(chunk: &Chunk) -> Option<u128> {
    chunk.row_ids_slice().iter().map(|r| r.as_u128()).min()
}

/// The rewrite of [`canonical_rrd`] on decoded messages.
fn canonical_messages(messages: Vec<LogMsg>, recording_id: &str) -> Result<Vec<LogMsg>, String> {
    let mut infos: Vec<SetStoreInfo> = Vec::new();
    let mut chunks: Vec<StoreChunk> = Vec::new();
    let mut activations: Vec<BlueprintActivationCommand> = Vec::new();
    // Stores in order of first appearance (the recording's comes first).
    let mut stores: Vec<StoreId> = Vec::new();
    for msg in messages {
        if !stores.contains(msg.store_id()) {
            stores.push(msg.store_id().clone());
        }
        match msg {
            LogMsg::SetStoreInfo(info) => infos.push(info),
            LogMsg::ArrowMsg(store, arrow) => {
                let chunk = Chunk::from_arrow_msg(&arrow).map_err(|e| format!("bad chunk: {e}"))?;
                chunks.push(StoreChunk { store, chunk });
            }
            LogMsg::BlueprintActivationCommand(cmd) => activations.push(cmd),
        }
    }

    // New store ids: the recording keeps its own (derived from the scenario
    // by the caller), blueprints get one derived from it.
    let mut blueprints = 0;
    let store_map: Vec<(StoreId, StoreId)> = stores
        .iter()
        .map(|s| {
            let new = match s.kind() {
                StoreKind::Recording => s.clone(),
                StoreKind::Blueprint => {
                    blueprints += 1;
                    let id = match blueprints {
                        1 => blueprint_id(recording_id),
                        n => format!("{}-{n}", blueprint_id(recording_id)),
                    };
                    s.clone().with_recording_id(id)
                }
            };
            (s.clone(), new)
        })
        .collect();
    let new_store = |s: &StoreId| {
        store_map
            .iter()
            .find(|(old, _)| old == s)
            .map_or_else(|| s.clone(), |(_, new)| new.clone())
    };

    let mut all_ids: Vec<u128> = infos.iter().map(|i| i.row_id.as_u128()).collect();
    for c in &chunks {
        all_ids.extend(c.chunk.row_ids_slice().iter().map(|r| r.as_u128()));
    }
    let ids = IdMap::new(all_ids);

    // Canonical chunk order: blueprints first (as the SDK sends them before
    // any data), stores in order of appearance, then by first row.
    let store_rank = |s: &StoreId| {
        let i = stores.iter().position(|x| x == s).unwrap_or(usize::MAX);
        (s.kind() != StoreKind::Blueprint, i)
    };
    chunks.sort_by_cached_key(|c| {
        (
            store_rank(&c.store),
            first_row(&c.chunk),
            c.chunk.entity_path().to_string(),
        )
    });

    // Blueprint UUIDs, renumbered in the order they were first logged.
    let mut uuids: BTreeMap<String, UuidMap> = BTreeMap::new();
    for c in chunks.iter().filter(|c| c.store.is_blueprint()) {
        let new_id = new_store(&c.store);
        let map = uuids
            .entry(new_id.recording_id().as_str().to_owned())
            .or_insert_with(|| UuidMap::new(new_id.recording_id().as_str()));
        for part in c.chunk.entity_path().iter() {
            map.add(part.unescaped_str());
        }
    }

    let mut out: Vec<LogMsg> = Vec::with_capacity(infos.len() + chunks.len() + activations.len());
    for mut info in infos {
        info.row_id = ids.map(info.row_id);
        info.info.store_id = new_store(&info.info.store_id);
        info.info.cloned_from = info.info.cloned_from.as_ref().map(new_store);
        out.push(LogMsg::SetStoreInfo(info));
    }
    let mut pending_activations = Some(activations);
    for (i, c) in chunks.into_iter().enumerate() {
        if !c.store.is_blueprint() {
            push_activations(&mut out, pending_activations.take(), &new_store);
        }
        let store = new_store(&c.store);
        let uuid_map = uuids.get(store.recording_id().as_str());
        let chunk_id = ChunkId::from_tuid(Tuid::from_nanos_and_inc(ID_BASE_NANOS, i as u64 + 1));
        let chunk = rewrite_chunk(&c.chunk, chunk_id, &ids, uuid_map)?;
        let arrow = chunk
            .to_arrow_msg()
            .map_err(|e| format!("cannot rebuild chunk: {e}"))?;
        out.push(LogMsg::ArrowMsg(store, arrow));
    }
    push_activations(&mut out, pending_activations.take(), &new_store);
    Ok(out)
}

/// Appends the blueprint activation commands (after the blueprint's chunks).
fn push_activations(
    out: &mut Vec<LogMsg>,
    activations: Option<Vec<BlueprintActivationCommand>>,
    new_store: &impl Fn(&StoreId) -> StoreId,
) {
    for mut cmd in activations.into_iter().flatten() {
        cmd.blueprint_id = new_store(&cmd.blueprint_id);
        out.push(LogMsg::BlueprintActivationCommand(cmd));
    }
}

/// `chunk` with id `id`, renumbered row ids, no wall-clock timeline (unless
/// it is the only one: dropping it would make the rows static) and, for a
/// blueprint, renumbered UUIDs.
fn rewrite_chunk(
    chunk: &Chunk,
    id: ChunkId,
    ids: &IdMap,
    uuids: Option<&UuidMap>,
) -> Result<Chunk, String> {
    let row_ids: Vec<RowId> = chunk
        .row_ids_slice()
        .iter()
        .map(|r| RowId::from_tuid(ids.map(r.as_tuid())))
        .collect();
    let mut timelines = chunk.timelines().clone();
    let wall_clock = [TimelineName::log_time(), TimelineName::log_tick()];
    if timelines.keys().any(|t| !wall_clock.contains(t)) {
        for t in &wall_clock {
            timelines.remove(t);
        }
    }
    let mut components = chunk.components().clone();
    let mut path = chunk.entity_path().clone();
    if let Some(map) = uuids.filter(|m| !m.is_empty()) {
        path = EntityPath::new(
            path.iter()
                .map(|p| EntityPathPart::from(map.replace_in(p.unescaped_str())))
                .collect(),
        );
        for list in components.list_arrays_mut() {
            let remapped = remap_array(&(Arc::new(list.clone()) as ArrayRef), map)?;
            *list = remapped.as_list::<i32>().clone();
        }
    }
    Chunk::new(
        id,
        path,
        None,
        RowId::arrow_from_slice(&row_ids),
        timelines,
        components,
    )
    .map_err(|e| format!("cannot rebuild chunk {}: {e}", chunk.entity_path()))
}

/// The UUIDs of one blueprint, old → new, in order of first appearance.
struct UuidMap {
    /// First half of every new UUID: a hash of the blueprint's id.
    prefix: u64,
    /// Old → new, as 16 bytes.
    bytes: BTreeMap<[u8; 16], [u8; 16]>,
    /// Old → new, as hyphenated lower-case text.
    text: Vec<(String, String)>,
}

impl UuidMap {
    fn new(blueprint_id: &str) -> Self {
        Self {
            prefix: fnv1a(blueprint_id.as_bytes()),
            bytes: BTreeMap::new(),
            text: Vec::new(),
        }
    }

    fn is_empty(&self) -> bool {
        self.text.is_empty()
    }

    /// Registers `s` if it is a UUID not seen yet.
    fn add(&mut self, s: &str) {
        let Some(old) = parse_uuid(s) else {
            return;
        };
        if self.bytes.contains_key(&old) {
            return;
        }
        let mut new = [0u8; 16];
        new[..8].copy_from_slice(&self.prefix.to_be_bytes());
        new[8..].copy_from_slice(&(self.text.len() as u64 + 1).to_be_bytes());
        // RFC 9562 version 8 (custom) and variant bits.
        new[6] = (new[6] & 0x0f) | 0x80;
        new[8] = (new[8] & 0x3f) | 0x80;
        self.bytes.insert(old, new);
        self.text.push((format_uuid(&old), format_uuid(&new)));
    }

    /// `s` with every known UUID replaced.
    fn replace_in(&self, s: &str) -> String {
        let mut s = s.to_owned();
        for (old, new) in &self.text {
            if s.contains(old.as_str()) {
                s = s.replace(old.as_str(), new);
            }
        }
        s
    }

    fn needs_replace(&self, s: &str) -> bool {
        self.text.iter().any(|(old, _)| s.contains(old.as_str()))
    }
}

/// 64-bit FNV-1a (stable across Rust versions, unlike `DefaultHasher`).
fn fnv1a(data: &[u8]) -> u64 {
    data.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

/// Parses a hyphenated UUID (`8-4-4-4-12` hex digits; no other form).
fn parse_uuid(s: &str) -> Option<[u8; 16]> {
    if s.len() != 36 {
        return None;
    }
    uuid::Uuid::try_parse(s).ok().map(|u| *u.as_bytes())
}

/// Formats 16 bytes as a hyphenated lower-case UUID.
fn format_uuid(b: &[u8; 16]) -> String {
    uuid::Uuid::from_bytes(*b).hyphenated().to_string()
}

/// `a` with the blueprint's UUIDs replaced in strings (entity paths,
/// container contents) and 16-byte values (the root container), through
/// lists and structs. Other arrays are returned as they are.
fn remap_array(a: &ArrayRef, map: &UuidMap) -> Result<ArrayRef, String> {
    let err = |e: rerun::external::arrow::error::ArrowError| format!("cannot rewrite ids: {e}");
    Ok(match a.data_type() {
        DataType::Utf8 => {
            let s = a.as_string::<i32>();
            if !s.iter().flatten().any(|v| map.needs_replace(v)) {
                return Ok(a.clone());
            }
            let new: StringArray = s.iter().map(|v| v.map(|v| map.replace_in(v))).collect();
            Arc::new(new)
        }
        DataType::List(_) => {
            let (field, offsets, values, nulls) = a.as_list::<i32>().clone().into_parts();
            let values = remap_array(&values, map)?;
            Arc::new(ListArray::try_new(field, offsets, values, nulls).map_err(err)?)
        }
        DataType::Struct(_) => {
            let (fields, columns, nulls) = a.as_struct().clone().into_parts();
            let columns = columns
                .iter()
                .map(|c| remap_array(c, map))
                .collect::<Result<Vec<_>, _>>()?;
            Arc::new(StructArray::try_new(fields, columns, nulls).map_err(err)?)
        }
        DataType::FixedSizeList(inner, 16) if inner.data_type() == &DataType::UInt8 => {
            let (field, size, values, nulls) = a.as_fixed_size_list().clone().into_parts();
            let bytes = values.as_primitive::<UInt8Type>();
            let new: Vec<u8> = remap_16(bytes.values(), map);
            let values: ArrayRef = Arc::new(UInt8Array::new(new.into(), bytes.nulls().cloned()));
            Arc::new(FixedSizeListArray::try_new(field, size, values, nulls).map_err(err)?)
        }
        DataType::FixedSizeBinary(16) => {
            let (size, values, nulls) = a
                .as_any()
                .downcast_ref::<FixedSizeBinaryArray>()
                .ok_or("cannot rewrite ids: bad fixed-size binary array")?
                .clone()
                .into_parts();
            let new = remap_16(&values, map);
            Arc::new(FixedSizeBinaryArray::try_new(size, new.into(), nulls).map_err(err)?)
        }
        _ => a.clone(),
    })
}

/// Consecutive 16-byte values with the known UUIDs replaced.
fn remap_16(bytes: &[u8], map: &UuidMap) -> Vec<u8> {
    bytes
        .chunks(16)
        .flat_map(|c| {
            let new = <[u8; 16]>::try_from(c)
                .ok()
                .and_then(|k| map.bytes.get(&k).copied());
            match new {
                Some(n) => n.to_vec(),
                None => c.to_vec(),
            }
        })
        .collect()
}

/// Rewrites the file's footer canonically: its manifests (one per store,
/// written in `HashMap` order, which the format leaves unspecified) sorted
/// by store id, and the columns of each manifest's schema (collected in
/// `HashMap` order) sorted by name, the order its checksum is computed in.
///
/// The footer is the tail of the file: an `End` message header, the footer
/// payload (a protobuf `RrdFooter { repeated RrdManifest manifests = 1; }`)
/// and the stream footer pointing at the payload with its checksum; all
/// three are written again.
fn canonical_footer(bytes: &mut Vec<u8>) -> Result<(), String> {
    use re_log_encoding::{
        MessageHeader, MessageKind, RawRrdManifest, RrdFooter, StreamFooter, ToApplication as _,
        ToTransport as _,
    };
    use rerun::external::arrow::datatypes::Schema;
    type ProtoFooter = <RrdFooter as re_log_encoding::ToTransport>::Output;
    let err = |m: &dyn std::fmt::Display| format!("unexpected footer: {m}");

    let footer = StreamFooter::from_rrd_bytes(bytes).map_err(|e| err(&e))?;
    let [entry] = footer.entries.as_slice() else {
        return Err(err(&"not exactly one footer entry"));
    };
    let span = entry.rrd_footer_byte_span_from_start_excluding_header;
    let start = usize::try_from(span.start).map_err(|e| err(&e))?;
    let end = usize::try_from(span.start + span.len).map_err(|e| err(&e))?;
    let header_start = start
        .checked_sub(MessageHeader::ENCODED_SIZE_BYTES)
        .ok_or_else(|| err(&"offset"))?;
    let payload = bytes
        .get(start..end)
        .ok_or_else(|| err(&"span out of file"))?;
    let footer = ProtoFooter::from_rrd_bytes(payload)
        .and_then(|f| f.to_application(()))
        .map_err(|e| err(&e))?;

    let mut manifests: Vec<RawRrdManifest> = footer.manifests.into_values().collect();
    manifests.sort_by(|a, b| a.store_id.cmp(&b.store_id));
    let mut payload = Vec::new();
    for mut m in manifests {
        let mut fields: Vec<_> = m.sorbet_schema.fields().iter().cloned().collect();
        fields.sort_by(|a, b| a.name().cmp(b.name()));
        m.sorbet_schema = Schema::new_with_metadata(fields, m.sorbet_schema.metadata().clone());
        let mut encoded = Vec::new();
        m.to_transport(())
            .and_then(|t| t.to_rrd_bytes(&mut encoded))
            .map_err(|e| err(&e))?;
        // Field 1, length-delimited.
        payload.push(1 << 3 | 2);
        push_varint(&mut payload, encoded.len() as u64);
        payload.extend_from_slice(&encoded);
    }

    bytes.truncate(header_start);
    let header = MessageHeader {
        kind: MessageKind::End,
        len: payload.len() as u64,
    };
    header.to_rrd_bytes(bytes).map_err(|e| err(&e))?;
    let payload_start = bytes.len() as u64;
    bytes.extend_from_slice(&payload);
    StreamFooter::from_rrd_footer_bytes(payload_start, &payload)
        .to_rrd_bytes(bytes)
        .map_err(|e| err(&e))?;
    Ok(())
}

/// Appends `v` as a protobuf varint.
fn push_varint(out: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        out.push((v as u8 & 0x7f) | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uuid_text_round_trips_and_rejects_non_uuids() {
        let s = "9093e6f2-352a-4112-8887-2d5529d1429b";
        let b = parse_uuid(s).unwrap();
        assert_eq!(b[0], 0x90);
        assert_eq!(b[15], 0x9b);
        assert_eq!(format_uuid(&b), s);
        assert_eq!(parse_uuid("ViewContents"), None);
        assert_eq!(parse_uuid("9093e6f2-352a-4112-8887-2d5529d1429g"), None);
        assert_eq!(parse_uuid("9093e6f2x352a-4112-8887-2d5529d1429b"), None);
    }

    #[test]
    fn uuids_are_renumbered_in_order_of_first_appearance() {
        let a = "9093e6f2-352a-4112-8887-2d5529d1429b";
        let b = "419dd9f9-b7c4-4c2e-837b-5a0af8963db7";
        let mut m = UuidMap::new("x-blueprint");
        m.add("container");
        m.add(b);
        m.add(a);
        m.add(b);
        assert_eq!(m.text.len(), 2);
        let (nb, na) = (&m.text[0].1, &m.text[1].1);
        assert!(nb.ends_with("-8000-000000000001"), "{nb}");
        assert!(na.ends_with("-8000-000000000002"), "{na}");
        assert_eq!(&nb[14..15], "8", "version 8: {nb}");
        assert_eq!(
            m.replace_in(&format!("/container/{a}, /view/{b}")),
            format!("/container/{na}, /view/{nb}")
        );
        // Another blueprint gets other ids for the same logging order.
        let mut other = UuidMap::new("y-blueprint");
        other.add(b);
        assert_ne!(other.text[0].1, *nb);
    }

    #[test]
    fn root_container_bytes_are_remapped_inside_lists() {
        use rerun::external::arrow::datatypes::Field;
        let a = "9093e6f2-352a-4112-8887-2d5529d1429b";
        let mut m = UuidMap::new("x-blueprint");
        m.add(a);
        let old = parse_uuid(a).unwrap();
        let new = m.bytes[&old];
        let item = Arc::new(Field::new("item", DataType::UInt8, false));
        let values: ArrayRef = Arc::new(UInt8Array::from(
            [old.to_vec(), [7u8; 16].to_vec()].concat(),
        ));
        let fsl: ArrayRef = Arc::new(FixedSizeListArray::new(item, 16, values, None));
        let out = remap_array(&fsl, &m).unwrap();
        let out = out.as_fixed_size_list();
        let got = out.values().as_primitive::<UInt8Type>().values().to_vec();
        assert_eq!(&got[..16], &new);
        assert_eq!(&got[16..], &[7u8; 16]);
    }

    #[test]
    fn id_map_keeps_order_and_is_dense() {
        let m = IdMap::new(vec![50, 7, 50, 1 << 100]);
        let r = |x: u128| m.map(Tuid::from_u128(x)).as_u128();
        assert_eq!(r(7), 1);
        assert_eq!(r(50), 2);
        assert_eq!(r(1 << 100), 3);
    }

    #[test]
    fn varints_are_protobuf_varints() {
        let enc = |v| {
            let mut o = Vec::new();
            push_varint(&mut o, v);
            o
        };
        assert_eq!(enc(0), [0]);
        assert_eq!(enc(127), [127]);
        assert_eq!(enc(300), [0xac, 0x02]);
        assert_eq!(enc(1 << 35).len(), 6);
    }
}
