//! BVH takes: parsing the HIERARCHY and MOTION sections into a [`Motion`], and cutting a
//! segment out of a take byte for byte.
//!
//! Accepted dialects: any number of position/rotation channels per joint in any order,
//! `End Site`, tabs or spaces, LF or CRLF, numbers with exponents. Every error carries the
//! line and what was expected; no input makes the parser panic (it is fuzzed).

use crate::motion::{Channel, Joint, MAX_DEPTH, MAX_JOINTS, Motion, Skeleton};
use glam::Vec3;
use std::path::Path;

/// A parse error: where (file, line) and what was wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{file}:{line}: {message}")]
pub struct BvhError {
    /// The file as given by the caller (`<input>` for bytes without a name).
    pub file: String,
    /// 1-based line number (0 when the error is about the whole file).
    pub line: usize,
    pub message: String,
}

impl BvhError {
    fn new(line: usize, message: impl Into<String>) -> BvhError {
        BvhError {
            file: "<input>".into(),
            line,
            message: message.into(),
        }
    }

    /// The same error attributed to `file`.
    pub fn in_file(mut self, file: impl Into<String>) -> BvhError {
        self.file = file.into();
        self
    }
}

/// Reads and parses a BVH file; errors name the file.
pub fn parse_file(path: &Path) -> Result<Motion, BvhError> {
    let name = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|e| BvhError::new(0, e.to_string()).in_file(&name))?;
    parse(&bytes).map_err(|e| e.in_file(name))
}

/// Parses a whole BVH text.
pub fn parse(bytes: &[u8]) -> Result<Motion, BvhError> {
    let mut cur = Cursor::new(bytes);
    let header = parse_header(&mut cur)?;
    let data = parse_frames(&mut cur, header.skeleton.channels, header.frames)?;
    Ok(Motion {
        skeleton: header.skeleton,
        frame_time: header.frame_time,
        frames: header.frames,
        data,
    })
}

/// Parses only the HIERARCHY and the MOTION header (frame count and time).
pub fn parse_header_only(bytes: &[u8]) -> Result<(Skeleton, usize, f32), BvhError> {
    let mut cur = Cursor::new(bytes);
    let h = parse_header(&mut cur)?;
    Ok((h.skeleton, h.frames, h.frame_time))
}

/// Cuts frames `start..=end` out of a take: the same HIERARCHY, the frame lines copied byte
/// for byte, and `Frames:` set to the new count.
pub fn cut(bytes: &[u8], start: usize, end: usize) -> Result<Vec<u8>, BvhError> {
    let mut cur = Cursor::new(bytes);
    let header = parse_header(&mut cur)?;
    if start > end || end >= header.frames {
        return Err(BvhError::new(
            0,
            format!(
                "segment {start}..={end} is outside the take's frames 0..={}",
                header.frames.saturating_sub(1)
            ),
        ));
    }
    let mut out = Vec::with_capacity(header.frames_value.0 + 64);
    out.extend_from_slice(&bytes[..header.frames_value.0]);
    out.extend_from_slice((end - start + 1).to_string().as_bytes());
    out.extend_from_slice(&bytes[header.frames_value.1..cur.pos]);
    let mut frame = 0;
    while frame <= end {
        let line_start = cur.pos;
        let Some(line) = cur.next_line() else {
            return Err(BvhError::new(
                cur.line,
                format!(
                    "expected frame {frame} of {}, found end of file",
                    header.frames
                ),
            ));
        };
        if is_blank(line) {
            continue;
        }
        if frame >= start {
            out.extend_from_slice(&bytes[line_start..cur.pos]);
        }
        frame += 1;
    }
    if !out.ends_with(b"\n") {
        out.push(b'\n');
    }
    Ok(out)
}

/// The channel a BVH file names (exporters disagree on case: `Xrotation`, `XRotation`).
fn channel_named(name: &str) -> Option<Channel> {
    // Exporters disagree on case ("Xrotation", "XRotation", "xrotation").
    Some(match name.to_ascii_lowercase().as_str() {
        "xposition" => Channel::Xposition,
        "yposition" => Channel::Yposition,
        "zposition" => Channel::Zposition,
        "xrotation" => Channel::Xrotation,
        "yrotation" => Channel::Yrotation,
        "zrotation" => Channel::Zrotation,
        _ => return None,
    })
}

struct Header {
    skeleton: Skeleton,
    frames: usize,
    frame_time: f32,
    /// Byte range of the number after `Frames:`.
    frames_value: (usize, usize),
}

/// A position in the input with line tracking. Tokens never span lines.
struct Cursor<'a> {
    bytes: &'a [u8],
    pos: usize,
    line: usize,
}

impl<'a> Cursor<'a> {
    fn new(bytes: &'a [u8]) -> Cursor<'a> {
        // A UTF-8 byte order mark is allowed before HIERARCHY.
        let pos = if bytes.starts_with(&[0xEF, 0xBB, 0xBF]) {
            3
        } else {
            0
        };
        Cursor {
            bytes,
            pos,
            line: 1,
        }
    }

    /// Skips whitespace including newlines.
    fn skip_ws(&mut self) {
        while let Some(&b) = self.bytes.get(self.pos) {
            match b {
                b'\n' => self.line += 1,
                b' ' | b'\t' | b'\r' | b'\x0c' | b'\x0b' => {}
                _ => break,
            }
            self.pos += 1;
        }
    }

    /// The next whitespace-separated token with its byte range, or None at end of input.
    fn token(&mut self) -> Option<(&'a [u8], usize)> {
        self.skip_ws();
        let start = self.pos;
        while let Some(&b) = self.bytes.get(self.pos) {
            if b.is_ascii_whitespace() {
                break;
            }
            self.pos += 1;
        }
        (self.pos > start).then(|| (&self.bytes[start..self.pos], start))
    }

    /// The rest of the current line (trimmed), consuming its terminator.
    fn rest_of_line(&mut self) -> &'a [u8] {
        let start = self.pos;
        while let Some(&b) = self.bytes.get(self.pos) {
            if b == b'\n' {
                break;
            }
            self.pos += 1;
        }
        let line = trim(&self.bytes[start..self.pos]);
        if self.pos < self.bytes.len() {
            self.pos += 1;
            self.line += 1;
        }
        line
    }

    /// The next raw line (without terminator) or None at end of input.
    fn next_line(&mut self) -> Option<&'a [u8]> {
        if self.pos >= self.bytes.len() {
            return None;
        }
        let start = self.pos;
        let len = self.bytes[start..]
            .iter()
            .position(|&b| b == b'\n')
            .unwrap_or(self.bytes.len() - start);
        self.pos = start + len;
        if self.pos < self.bytes.len() {
            self.pos += 1;
        }
        self.line += 1;
        Some(&self.bytes[start..start + len])
    }

    fn expect_token(&mut self, what: &str) -> Result<(&'a [u8], usize), BvhError> {
        let line = self.line;
        self.token()
            .ok_or_else(|| BvhError::new(line, format!("expected {what}, found end of file")))
    }

    fn expect_keyword(&mut self, keyword: &str) -> Result<(), BvhError> {
        let (tok, _) = self.expect_token(&format!("`{keyword}`"))?;
        if tok == keyword.as_bytes() {
            Ok(())
        } else {
            Err(self.unexpected(&format!("`{keyword}`"), tok))
        }
    }

    fn expect_number(&mut self, what: &str) -> Result<f32, BvhError> {
        let (tok, _) = self.expect_token(what)?;
        parse_number(tok).ok_or_else(|| self.unexpected(what, tok))
    }

    fn unexpected(&self, expected: &str, found: &[u8]) -> BvhError {
        BvhError::new(
            self.line,
            format!("expected {expected}, found `{}`", shown(found)),
        )
    }
}

fn is_blank(line: &[u8]) -> bool {
    line.iter().all(|b| b.is_ascii_whitespace())
}

fn trim(s: &[u8]) -> &[u8] {
    let start = s
        .iter()
        .position(|b| !b.is_ascii_whitespace())
        .unwrap_or(s.len());
    let end = s
        .iter()
        .rposition(|b| !b.is_ascii_whitespace())
        .map_or(start, |e| e + 1);
    &s[start..end]
}

/// A token as text for an error message, shortened and with odd bytes escaped.
fn shown(tok: &[u8]) -> String {
    let s: String = String::from_utf8_lossy(&tok[..tok.len().min(40)])
        .chars()
        .flat_map(char::escape_debug)
        .collect();
    if tok.len() > 40 { format!("{s}…") } else { s }
}

fn parse_header(cur: &mut Cursor) -> Result<Header, BvhError> {
    cur.expect_keyword("HIERARCHY")?;
    let (tok, _) = cur.expect_token("`ROOT`")?;
    if tok != b"ROOT" {
        return Err(cur.unexpected("`ROOT`", tok));
    }
    let skeleton = parse_hierarchy(cur)?;
    let (tok, _) = cur.expect_token("`MOTION`")?;
    match tok {
        b"MOTION" => {}
        b"ROOT" => {
            return Err(BvhError::new(
                cur.line,
                "a second ROOT: files with several skeletons are not supported",
            ));
        }
        _ => return Err(cur.unexpected("`MOTION`", tok)),
    }
    cur.expect_keyword("Frames:")?;
    let (tok, tok_start) = cur.expect_token("the frame count")?;
    let frames = std::str::from_utf8(tok)
        .ok()
        .and_then(|s| s.parse::<usize>().ok())
        .ok_or_else(|| cur.unexpected("a frame count after `Frames:`", tok))?;
    let frames_value = (tok_start, tok_start + tok.len());
    cur.expect_keyword("Frame")?;
    cur.expect_keyword("Time:")?;
    let frame_time = cur.expect_number("the frame time after `Frame Time:`")?;
    if frame_time <= 0.0 {
        return Err(BvhError::new(
            cur.line,
            format!("expected a positive frame time, found {frame_time}"),
        ));
    }
    // The frame lines start on the next line.
    let rest = cur.rest_of_line();
    if !rest.is_empty() {
        return Err(cur.unexpected("a line break after the frame time", rest));
    }
    Ok(Header {
        skeleton,
        frames,
        frame_time,
        frames_value,
    })
}

/// Parses from just after `ROOT` to the closing brace of the root joint.
fn parse_hierarchy(cur: &mut Cursor) -> Result<Skeleton, BvhError> {
    let mut joints: Vec<Joint> = Vec::new();
    let mut channels = 0usize;
    // Stack of open blocks: Some(joint index) for a joint, None for an End Site.
    let mut stack: Vec<Option<usize>> = Vec::new();
    let mut name = joint_name(cur, "ROOT")?;
    let mut end_site = false;
    loop {
        // Opening a block: `{ OFFSET x y z [CHANNELS n ...]`.
        cur.expect_keyword("{")?;
        if stack.len() >= MAX_DEPTH {
            return Err(BvhError::new(
                cur.line,
                format!("hierarchy nested deeper than {MAX_DEPTH} levels"),
            ));
        }
        cur.expect_keyword("OFFSET")?;
        let offset = Vec3::new(
            cur.expect_number("the OFFSET's x")?,
            cur.expect_number("the OFFSET's y")?,
            cur.expect_number("the OFFSET's z")?,
        );
        let parent = stack.last().copied().flatten();
        if end_site {
            let Some(p) = parent else {
                return Err(BvhError::new(cur.line, "End Site outside a joint"));
            };
            joints[p].end_site = Some(offset);
            stack.push(None);
        } else {
            if joints.len() >= MAX_JOINTS {
                return Err(BvhError::new(
                    cur.line,
                    format!("more than {MAX_JOINTS} joints"),
                ));
            }
            let chans = parse_channels(cur, &name)?;
            joints.push(Joint {
                name: std::mem::take(&mut name),
                parent,
                offset,
                first_channel: channels,
                channels: chans,
                end_site: None,
            });
            channels += joints.last().map_or(0, |j| j.channels.len());
            stack.push(Some(joints.len() - 1));
        }
        // Inside a block: children or the closing brace.
        loop {
            let (tok, _) = cur.expect_token("`JOINT`, `End Site` or `}`")?;
            match tok {
                b"}" => {
                    stack.pop();
                    if stack.is_empty() {
                        return Ok(Skeleton { joints, channels });
                    }
                }
                b"JOINT" if stack.last().is_some_and(Option::is_some) => {
                    name = joint_name(cur, "JOINT")?;
                    end_site = false;
                    break;
                }
                b"End" if stack.last().is_some_and(Option::is_some) => {
                    cur.expect_keyword("Site")?;
                    end_site = true;
                    break;
                }
                _ => return Err(cur.unexpected("`JOINT`, `End Site` or `}`", tok)),
            }
        }
    }
}

fn joint_name(cur: &mut Cursor, keyword: &str) -> Result<String, BvhError> {
    let line = cur.line;
    let name = cur.rest_of_line();
    if name.is_empty() || name == b"{" {
        return Err(BvhError::new(
            line,
            format!("expected a name after {keyword}"),
        ));
    }
    String::from_utf8(name.to_vec())
        .map_err(|_| BvhError::new(line, format!("the {keyword} name is not UTF-8")))
}

fn parse_channels(cur: &mut Cursor, joint: &str) -> Result<Vec<Channel>, BvhError> {
    let save = (cur.pos, cur.line);
    let (tok, _) = cur.expect_token("`CHANNELS` or `JOINT`")?;
    if tok != b"CHANNELS" {
        // A joint without channels is legal (it never moves relative to its parent).
        (cur.pos, cur.line) = save;
        return Ok(Vec::new());
    }
    let (tok, _) = cur.expect_token("the channel count")?;
    let n = std::str::from_utf8(tok)
        .ok()
        .and_then(|s| s.parse::<usize>().ok())
        .filter(|&n| n <= 6)
        .ok_or_else(|| cur.unexpected(&format!("a channel count 0..=6 for joint {joint}"), tok))?;
    let mut chans = Vec::with_capacity(n);
    for _ in 0..n {
        let (tok, _) = cur.expect_token("a channel name")?;
        let ch = std::str::from_utf8(tok)
            .ok()
            .and_then(channel_named)
            .ok_or_else(|| {
                cur.unexpected(
                    &format!("a channel name (Xposition .. Zrotation) for joint {joint}"),
                    tok,
                )
            })?;
        if chans.contains(&ch) {
            return Err(BvhError::new(
                cur.line,
                format!("joint {joint} lists channel {ch:?} twice"),
            ));
        }
        chans.push(ch);
    }
    Ok(chans)
}

fn parse_frames(cur: &mut Cursor, channels: usize, frames: usize) -> Result<Vec<f32>, BvhError> {
    // The declared count may lie: never reserve more than the remaining bytes can hold.
    let remaining = cur.bytes.len() - cur.pos;
    let plausible = if channels == 0 {
        frames
    } else {
        remaining / (2 * channels) + 1
    };
    let mut data = Vec::with_capacity(frames.min(plausible).saturating_mul(channels));
    let mut frame = 0;
    while frame < frames {
        let line_no = cur.line;
        let Some(line) = cur.next_line() else {
            return Err(BvhError::new(
                line_no,
                format!("expected {frames} frames (from `Frames:`), found only {frame}"),
            ));
        };
        if is_blank(line) {
            continue;
        }
        let before = data.len();
        parse_frame_line(line, &mut data).map_err(|col| {
            BvhError::new(
                line_no,
                format!(
                    "frame {frame}: expected a number, found `{}`",
                    shown(token_at(line, col))
                ),
            )
        })?;
        let got = data.len() - before;
        if got != channels {
            return Err(BvhError::new(
                line_no,
                format!("frame {frame}: expected {channels} values, found {got}"),
            ));
        }
        frame += 1;
    }
    while let Some(line) = cur.next_line() {
        if !is_blank(line) {
            return Err(BvhError::new(
                cur.line - 1,
                format!("more frame lines than the {frames} that `Frames:` declares"),
            ));
        }
    }
    Ok(data)
}

fn token_at(line: &[u8], col: usize) -> &[u8] {
    let rest = &line[col.min(line.len())..];
    let end = rest
        .iter()
        .position(|b| b.is_ascii_whitespace())
        .unwrap_or(rest.len());
    &rest[..end]
}

/// Appends the numbers of one frame line; on a bad number returns its column.
fn parse_frame_line(line: &[u8], out: &mut Vec<f32>) -> Result<(), usize> {
    let mut i = 0;
    let n = line.len();
    loop {
        while i < n && matches!(line[i], b' ' | b'\t' | b'\r' | b',') {
            i += 1;
        }
        if i >= n {
            return Ok(());
        }
        let start = i;
        match fast_number(line, &mut i) {
            Some(v) => out.push(v),
            None => return Err(start),
        }
    }
}

const POW10: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
    1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
];

/// Parses a decimal number starting at `*i`, advancing `*i` past it. The fast path (a
/// mantissa below 2^53 and a power of ten within ±22, as in all real BVH data) is exact: both
/// are exact doubles, so one product or quotient is the correctly rounded value; anything else
/// goes through the standard library. Either way the value is the double the text names,
/// rounded to f32. Non-finite values are refused.
fn fast_number(s: &[u8], i: &mut usize) -> Option<f32> {
    let start = *i;
    let mut j = start;
    let neg = match s.get(j) {
        Some(b'-') => {
            j += 1;
            true
        }
        Some(b'+') => {
            j += 1;
            false
        }
        _ => false,
    };
    // Up to 19 digits fit a u64; a longer mantissa takes the slow path.
    let mut mant: u64 = 0;
    let int_start = j;
    j = digits(s, j, &mut mant);
    let int_digits = j - int_start;
    let mut frac_digits = 0;
    if s.get(j) == Some(&b'.') {
        let frac_start = j + 1;
        j = digits(s, frac_start, &mut mant);
        frac_digits = j - frac_start;
    }
    if int_digits + frac_digits == 0 {
        return None;
    }
    let mut exp10 = -(frac_digits as i32);
    if matches!(s.get(j), Some(b'e' | b'E')) {
        j += 1;
        let eneg = match s.get(j) {
            Some(b'-') => {
                j += 1;
                true
            }
            Some(b'+') => {
                j += 1;
                false
            }
            _ => false,
        };
        let mut e: i32 = 0;
        let e_start = j;
        while let Some(d) = s.get(j).map(|b| b.wrapping_sub(b'0')).filter(|d| *d <= 9) {
            e = e.saturating_mul(10).saturating_add(d as i32);
            j += 1;
        }
        if j == e_start {
            return None;
        }
        exp10 = exp10.saturating_add(if eneg { -e } else { e });
    }
    if j < s.len() && !matches!(s[j], b' ' | b'\t' | b'\r' | b'\n' | b',') {
        return None;
    }
    *i = j;
    let fast = int_digits + frac_digits <= 19 && mant < 1 << 53 && exp10.unsigned_abs() <= 22;
    let v = if fast {
        let m = mant as f64;
        if exp10 >= 0 {
            m * POW10[exp10 as usize]
        } else {
            scaled_down(m, (-exp10) as usize)
        }
    } else {
        let text = std::str::from_utf8(&s[start..j]).ok()?;
        text.trim_start_matches(['+', '-']).parse::<f64>().ok()?
    };
    let v = if neg { -v } else { v } as f32;
    v.is_finite().then_some(v)
}

/// `m / 10^k` as the f32 that the exact double quotient rounds to. A product with the
/// double nearest `10^-k` is within 2 units in the last place of that quotient and a
/// division costs as much as the rest of the number: the product is kept unless the bits the
/// f32 drops are so near half a unit that the small error could round it the other way
/// (then the quotient is computed). `m` is below 2^53 and `k` at most 22, so the value is a
/// normal f32 or zero and the f32 drops the low 29 bits of the double's mantissa.
#[inline]
fn scaled_down(m: f64, k: usize) -> f64 {
    let v = m * NEG_POW10[k];
    let dropped = v.to_bits() & ((1 << 29) - 1);
    if dropped.abs_diff(1 << 28) <= 16 {
        m / POW10[k]
    } else {
        v
    }
}

/// `10^-k` for k in 0..=22, each the double nearest it.
const NEG_POW10: [f64; 23] = [
    1e0, 1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11, 1e-12, 1e-13, 1e-14,
    1e-15, 1e-16, 1e-17, 1e-18, 1e-19, 1e-20, 1e-21, 1e-22,
];

/// Reads the decimal digits from `s[j..]` into `mant` (wrapping past 19 digits: the caller
/// then takes the slow path) and returns where they end.
#[inline]
fn digits(s: &[u8], mut j: usize, mant: &mut u64) -> usize {
    while let Some(&b) = s.get(j) {
        let d = b.wrapping_sub(b'0');
        if d > 9 {
            break;
        }
        *mant = mant.wrapping_mul(10).wrapping_add(d as u64);
        j += 1;
    }
    j
}

/// Parses a single number token (header fields; also the ASF/AMC reader's numbers).
pub(crate) fn parse_number(tok: &[u8]) -> Option<f32> {
    let mut i = 0;
    let v = fast_number(tok, &mut i)?;
    (i == tok.len()).then_some(v)
}

#[cfg(test)]
mod tests;
