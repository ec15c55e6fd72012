//! The byte encoding of the store's values: a small little-endian codec ([`Enc`]/[`Dec`])
//! and the encode/decode pair of each table's value. Decoding never panics on bad bytes: a
//! value that does not parse is a [`StoreError::Corrupt`] naming its table and key.

use super::{FileRecord, FileState, Result, StoreError, Track};
// Written against the type by name: wherever it is defined, only this import changes.
use super::GenerationRecord;
use motionmap_engine::cluster::Clustering;
use motionmap_engine::map::Map;
use motionmap_engine::samples::Source;

/// Little-endian value writer.
#[derive(Default)]
struct Enc(Vec<u8>);

impl Enc {
    fn u8(&mut self, v: u8) -> &mut Self {
        self.0.push(v);
        self
    }
    fn u32(&mut self, v: u32) -> &mut Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    fn u64(&mut self, v: u64) -> &mut Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    fn f32(&mut self, v: f32) -> &mut Self {
        self.u32(v.to_bits())
    }
    fn f64(&mut self, v: f64) -> &mut Self {
        self.u64(v.to_bits())
    }
    fn str(&mut self, s: &str) -> &mut Self {
        self.u32(s.len() as u32);
        self.0.extend_from_slice(s.as_bytes());
        self
    }
    fn u32s(&mut self, v: &[u32]) -> &mut Self {
        self.u32(v.len() as u32);
        for x in v {
            self.u32(*x);
        }
        self
    }
    fn f32s(&mut self, v: &[f32]) -> &mut Self {
        self.u32(v.len() as u32);
        for x in v {
            self.f32(*x);
        }
        self
    }
}

/// Little-endian value reader; running out of bytes is a corrupt entry.
struct Dec<'a> {
    bytes: &'a [u8],
    table: &'static str,
    key: String,
}

impl<'a> Dec<'a> {
    fn new(bytes: &'a [u8], table: &'static str, key: impl ToString) -> Dec<'a> {
        Dec {
            bytes,
            table,
            key: key.to_string(),
        }
    }
    fn corrupt(&self, what: &'static str) -> StoreError {
        StoreError::Corrupt {
            table: self.table,
            key: self.key.clone(),
            what,
        }
    }
    /// Whether every byte was read (an optional trailing field is absent).
    fn at_end(&self) -> bool {
        self.bytes.is_empty()
    }
    fn take(&mut self, n: usize) -> Result<&'a [u8]> {
        if self.bytes.len() < n {
            return Err(self.corrupt("truncated value"));
        }
        let (a, b) = self.bytes.split_at(n);
        self.bytes = b;
        Ok(a)
    }
    fn u8(&mut self) -> Result<u8> {
        Ok(self.take(1)?[0])
    }
    fn u32(&mut self) -> Result<u32> {
        Ok(u32::from_le_bytes(self.take(4)?.try_into().unwrap()))
    }
    fn u64(&mut self) -> Result<u64> {
        Ok(u64::from_le_bytes(self.take(8)?.try_into().unwrap()))
    }
    fn f32(&mut self) -> Result<f32> {
        Ok(f32::from_bits(self.u32()?))
    }
    fn f64(&mut self) -> Result<f64> {
        Ok(f64::from_bits(self.u64()?))
    }
    fn str(&mut self) -> Result<String> {
        let n = self.u32()? as usize;
        let b = self.take(n)?;
        String::from_utf8(b.to_vec()).map_err(|_| self.corrupt("text is not UTF-8"))
    }
    fn u32s(&mut self) -> Result<Vec<u32>> {
        let n = self.u32()? as usize;
        let b = self.take(n.checked_mul(4).ok_or_else(|| self.corrupt("length"))?)?;
        Ok(b.chunks_exact(4)
            .map(|c| u32::from_le_bytes(c.try_into().unwrap()))
            .collect())
    }
    fn f32s(&mut self) -> Result<Vec<f32>> {
        Ok(self.u32s()?.into_iter().map(f32::from_bits).collect())
    }
}

/// A `u64` value of the meta table.
pub(super) fn read_u64(v: &[u8], key: &'static str) -> Result<u64> {
    Dec::new(v, "meta", key).u64()
}

/// A file record without its id (the key).
pub(super) fn encode_file(r: &FileRecord) -> Vec<u8> {
    let mut e = Enc::default();
    let state = match r.state {
        FileState::Pending => 0,
        FileState::Indexed => 1,
        FileState::Failed => 2,
    };
    e.str(&r.path)
        .u64(r.size)
        .u64(r.mtime_ns as u64)
        .u64(r.hash)
        .u8(state)
        .u32(r.frames)
        .f32(r.frame_time)
        .str(r.error.as_deref().unwrap_or(""));
    // Added after schema 2 shipped: a record without it has none.
    if let Some(s) = &r.skeleton {
        e.str(s);
    }
    e.0
}

/// The record of file `id` from its value.
pub(super) fn decode_file(id: u32, v: &[u8]) -> Result<FileRecord> {
    let mut d = Dec::new(v, "files", id);
    let path = d.str()?;
    let size = d.u64()?;
    let mtime_ns = d.u64()? as i64;
    let hash = d.u64()?;
    let state = match d.u8()? {
        0 => FileState::Pending,
        1 => FileState::Indexed,
        2 => FileState::Failed,
        _ => return Err(d.corrupt("unknown file state")),
    };
    let frames = d.u32()?;
    let frame_time = d.f32()?;
    let error = Some(d.str()?).filter(|s| !s.is_empty());
    let skeleton = if d.at_end() { None } else { Some(d.str()?) };
    Ok(FileRecord {
        id,
        path,
        size,
        mtime_ns,
        hash,
        state,
        frames,
        frame_time,
        error,
        skeleton,
    })
}

/// A sample: its source, then its vector.
pub(super) fn encode_sample(src: &Source, v: &[f32]) -> Vec<u8> {
    let mut e = Enc::default();
    e.u32(src.file).u32(src.frame).f32s(v);
    e.0
}

/// Sample number `seq` from its value.
pub(super) fn decode_sample(seq: u64, v: &[u8]) -> Result<(Source, Vec<f32>)> {
    let mut d = Dec::new(v, "samples", seq);
    let file = d.u32()?;
    let frame = d.u32()?;
    Ok((Source { file, frame }, d.f32s()?))
}

/// The file of an encoded sample, read without decoding the rest (`None` if too short).
pub(super) fn sample_file(v: &[u8]) -> Option<u32> {
    Some(u32::from_le_bytes(v.get(..4)?.try_into().unwrap()))
}

/// A generation record without its id (the key).
pub(super) fn encode_generation(g: &GenerationRecord) -> Vec<u8> {
    let mut e = Enc::default();
    e.u32(g.map.nx as u32)
        .u32(g.map.ny as u32)
        .u32(g.map.dim as u32)
        .f32s(&g.map.nodes)
        .u32s(&g.clustering.labels)
        .u32s(
            &g.clustering
                .borders
                .iter()
                .map(|&b| b as u32)
                .collect::<Vec<_>>(),
        )
        .u32s(&g.clustering.icons)
        .f32(g.quantization_error)
        .f32(g.topographic_error)
        .u64(g.samples)
        .f64(g.seconds)
        .u32(g.epochs)
        .str(&g.trainer);
    e.0
}

/// Generation `id` from its value.
pub(super) fn decode_generation(id: u64, v: &[u8]) -> Result<GenerationRecord> {
    let mut d = Dec::new(v, "generations", id);
    let nx = d.u32()? as usize;
    let ny = d.u32()? as usize;
    let dim = d.u32()? as usize;
    let nodes = d.f32s()?;
    // Checked: the sizes of a corrupt value can overflow.
    if nx.checked_mul(ny).and_then(|n| n.checked_mul(dim)) != Some(nodes.len()) {
        return Err(d.corrupt("model vectors do not fill the grid"));
    }
    let labels = d.u32s()?;
    let borders = d.u32s()?.into_iter().map(|b| b != 0).collect();
    let icons = d.u32s()?;
    Ok(GenerationRecord {
        id,
        map: Map { nx, ny, dim, nodes },
        clustering: Clustering {
            labels,
            borders,
            icons,
        },
        quantization_error: d.f32()?,
        topographic_error: d.f32()?,
        samples: d.u64()?,
        seconds: d.f64()?,
        epochs: d.u32()?,
        trainer: d.str()?,
    })
}

/// Bare little-endian `u32`s (nodes and runs values), without a length.
pub(super) fn encode_u32s(v: &[u32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

/// The `u32`s of a `table` value of `file`.
pub(super) fn decode_u32s(v: &[u8], table: &'static str, file: u32) -> Result<Vec<u32>> {
    if !v.len().is_multiple_of(4) {
        return Err(Dec::new(v, table, file).corrupt("length is not a multiple of 4"));
    }
    Ok(v.chunks_exact(4)
        .map(|c| u32::from_le_bytes(c.try_into().unwrap()))
        .collect())
}

/// The `f32`s of a vectors value appended to `out` (a trailing partial float is ignored).
pub(super) fn decode_f32s_into(v: &[u8], out: &mut Vec<f32>) {
    out.extend(
        v.chunks_exact(4)
            .map(|c| f32::from_le_bytes(c.try_into().unwrap())),
    );
}

/// The facts table's format version (the first byte of a value).
const TRACK_VERSION: u8 = 1;

/// A facts track: version, frame time, frames, then each per-frame array in turn.
pub(super) fn encode_track(t: &Track) -> Vec<u8> {
    let mut e = Enc::default();
    e.u8(TRACK_VERSION).f32(t.frame_time).u32(t.frames() as u32);
    t.distance.iter().for_each(|&v| _ = e.f64(v));
    t.heading.iter().for_each(|&v| _ = e.f32(v));
    t.planted.iter().for_each(|&v| _ = e.u32(v));
    t.feet.iter().for_each(|&v| _ = e.u32(v));
    t.slide.iter().for_each(|&v| _ = e.f64(v));
    t.pelvis.iter().for_each(|&v| _ = e.f32(v));
    e.0
}

/// The facts track of file `id` from its value.
pub(super) fn decode_track(id: u32, v: &[u8]) -> Result<Track> {
    let mut d = Dec::new(v, "facts", id);
    if d.u8()? != TRACK_VERSION {
        return Err(d.corrupt("unknown facts version"));
    }
    let frame_time = d.f32()?;
    let n = d.u32()? as usize;
    // 32 bytes a frame: a length the value cannot hold is refused before allocating.
    if d.bytes.len() != n.saturating_mul(32) {
        return Err(d.corrupt("facts arrays do not match their frame count"));
    }
    let f64s = |d: &mut Dec| (0..n).map(|_| d.f64()).collect::<Result<Vec<_>>>();
    let f32s = |d: &mut Dec| (0..n).map(|_| d.f32()).collect::<Result<Vec<_>>>();
    let u32s = |d: &mut Dec| (0..n).map(|_| d.u32()).collect::<Result<Vec<_>>>();
    Ok(Track {
        frame_time,
        distance: f64s(&mut d)?,
        heading: f32s(&mut d)?,
        planted: u32s(&mut d)?,
        feet: u32s(&mut d)?,
        slide: f64s(&mut d)?,
        pelvis: f32s(&mut d)?,
    })
}
