//! The posture vectors table: each take's frame-major `f32` vectors cut into chunks of
//! [`CHUNK_BYTES`] (one 16 KiB leaf each), keyed by (take, chunk), so that a query
//! re-ranking a hundred segments reads their frames (a chunk or two each) and not their
//! whole takes.

use super::Result;
use super::codec::decode_f32s_into;
use motionmap_engine::pose::DIM;
use redb::{AccessGuard, ReadableTable, TableDefinition, WriteTransaction};

/// (take, chunk) → bytes `chunk × CHUNK_BYTES ..` of the take's vectors (little-endian `f32`s,
/// frame-major).
pub(super) const VECTORS: TableDefinition<(u32, u32), &[u8]> =
    TableDefinition::new("vector_chunks");

/// Bytes a chunk holds (the last one of a take fewer): as many whole frames of the posture
/// vector as fit, with the leaf's header and the key, in [`LEAF_BYTES`] (71 frames of 57
/// floats). redb gives a value of more than a page a leaf of its own, of a power-of-two
/// number of 4 KiB pages: a chunk one byte over 16 KiB would take 32 KiB of the file, and be
/// read whole.
pub(super) const CHUNK_BYTES: usize = (LEAF_BYTES - LEAF_OVERHEAD) / (DIM * 4) * (DIM * 4);

/// The leaf a full chunk fills: four 4 KiB pages.
const LEAF_BYTES: usize = 16 << 10;
/// What a leaf holds besides one chunk's bytes (its header, the value's end offset, the
/// 8-byte key), with room to spare.
const LEAF_OVERHEAD: usize = 64;

// A chunk is whole frames, fits its leaf, and no further frame would.
const _: () = assert!(CHUNK_BYTES.is_multiple_of(DIM * 4));
const _: () = assert!(CHUNK_BYTES + LEAF_OVERHEAD <= LEAF_BYTES);
const _: () = assert!(CHUNK_BYTES + DIM * 4 + LEAF_OVERHEAD > LEAF_BYTES);

/// Stores `vectors` as take `id`'s (its old chunks must be gone: [`remove`]).
pub(super) fn insert(txn: &WriteTransaction, id: u32, vectors: &[f32]) -> Result<()> {
    let mut table = txn.open_table(VECTORS)?;
    let mut bytes = Vec::with_capacity(CHUNK_BYTES.min(vectors.len() * 4));
    for (chunk, floats) in (0u32..).zip(vectors.chunks(CHUNK_BYTES / 4)) {
        bytes.clear();
        bytes.extend(floats.iter().flat_map(|x| x.to_le_bytes()));
        table.insert((id, chunk), bytes.as_slice())?;
    }
    Ok(())
}

/// Removes every chunk of take `id`.
pub(super) fn remove(txn: &WriteTransaction, id: u32) -> Result<()> {
    txn.open_table(VECTORS)?
        .retain_in((id, 0)..=(id, u32::MAX), |_, _| false)?;
    Ok(())
}

/// Appends take `id`'s whole vectors to `out` (nothing for a take without any).
pub(super) fn read_all(
    table: &impl ReadableTable<(u32, u32), &'static [u8]>,
    id: u32,
    out: &mut Vec<f32>,
) -> Result<()> {
    for entry in table.range((id, 0)..=(id, u32::MAX))? {
        decode_f32s_into(entry?.1.value(), out);
    }
    Ok(())
}

/// Reads spans of frames chunk by chunk, keeping the last chunk read for the next span (the
/// spans of a query come sorted by take, and neighbours often share a chunk).
pub(super) struct SpanReader<'t, T> {
    table: &'t T,
    last: Option<(ChunkKey, AccessGuard<'t, &'static [u8]>)>,
}

/// A chunk's key: (take, chunk).
type ChunkKey = (u32, u32);

impl<'t, T: ReadableTable<(u32, u32), &'static [u8]>> SpanReader<'t, T> {
    pub(super) fn new(table: &'t T) -> Self {
        SpanReader { table, last: None }
    }

    /// Frames `start..=end` (`dim` floats each) of take `id` into `out` (cleared first),
    /// reading only the chunks that hold them; false (and `out` partial) when the take
    /// lacks some.
    pub(super) fn read(
        &mut self,
        id: u32,
        (start, end): (u32, u32),
        dim: usize,
        out: &mut Vec<f32>,
    ) -> Result<bool> {
        out.clear();
        let frame = dim * 4;
        let (from, to) = (start as usize * frame, (end as usize + 1) * frame);
        if dim == 0 || from >= to {
            return Ok(dim == 0);
        }
        let chunk_of = |byte: usize| u32::try_from(byte / CHUNK_BYTES).unwrap_or(u32::MAX);
        // One lookup a chunk: cheaper than a range's cursor for the one or two most spans
        // need.
        for chunk in chunk_of(from)..=chunk_of(to - 1) {
            let key = (id, chunk);
            if self.last.as_ref().is_none_or(|(k, _)| *k != key) {
                self.last = None;
                match self.table.get(key)? {
                    Some(value) => self.last = Some((key, value)),
                    None => return Ok(false),
                }
            }
            let Some((_, value)) = &self.last else {
                return Ok(false);
            };
            let bytes = value.value();
            let at = chunk as usize * CHUNK_BYTES;
            let lo = from.saturating_sub(at).min(bytes.len());
            // `chunk` holds at most byte `to - 1`, so `at < to`.
            let hi = (to - at).min(bytes.len()).max(lo);
            decode_f32s_into(&bytes[lo..hi], out);
        }
        Ok(out.len() * 4 == to - from)
    }
}
