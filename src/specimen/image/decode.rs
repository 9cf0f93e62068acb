//! Decoding grey images: PNG (via the png crate) and PGM (P2, P5).

use super::*;

/// The 8-byte PNG signature.
pub(super) const PNG_SIGNATURE: &[u8] = b"\x89PNG\r\n\x1a\n";

/// Reads a grey image: returns `(width, height, grey)` with `grey` in raster order (row 0 = top
/// row of the file), one level 0..=255 per pixel.
///
/// The format is recognised by its content, not by the file extension:
/// - PNG, 8 bits per sample (or fewer). Grey is taken as is; grey+alpha takes the grey channel
///   (alpha ignored); RGB, RGBA and palette images take the integer Rec. 601 luma
///   `(299 R + 587 G + 114 B + 500) / 1000` (alpha ignored), which is exactly the common value
///   when R = G = B. Grey images of 1, 2 or 4 bits are scaled to 0..=255 (e.g. 1-bit: 0, 255).
///   16-bit PNGs are refused.
/// - PGM, binary `P5` or plain/ASCII `P2`, maxval 1..=255 (larger maxval = 16-bit, refused).
///   `#` comments are allowed in the header (and between P2 samples). Levels are scaled to
///   0..=255 as `round(v * 255 / maxval)`, so maxval 255 is read as is. Only the first image
///   of a multi-image file is read.
///
/// Errors are `"image <path>: <what is wrong>"`: missing/unreadable, empty, not an image,
/// 16-bit, truncated or malformed, no pixels.
pub fn read_grey(path: &Path) -> Result<(usize, usize, Vec<u8>), String> {
    let name = path.display();
    let bytes = crate::files::check_regular(path).and_then(|_| fs::read(path)).map_err(|e| format!("image {name}: cannot read the file: {e}"))?;
    if bytes.is_empty() {
        return Err(format!("image {name}: the file is empty"));
    }
    decode_grey(&bytes).map_err(|e| format!("image {name}: {e}"))
}

/// Decodes a grey image held in memory (the rules of [`read_grey`]); errors say what is wrong.
pub fn decode_grey(bytes: &[u8]) -> Result<(usize, usize, Vec<u8>), String> {
    let decoded = if bytes.starts_with(PNG_SIGNATURE) {
        decode_png(bytes)
    } else if bytes.starts_with(b"P5") || bytes.starts_with(b"P2") {
        decode_pgm(bytes)
    } else if bytes.len() >= 2 && bytes[0] == b'P' && matches!(bytes[1], b'1' | b'3' | b'4' | b'6' | b'7') {
        Err(format!("a netpbm file of type P{} is not supported; use a greyscale PGM (P2 or P5) or an 8-bit PNG", bytes[1] as char))
    } else {
        Err("not an image: expected an 8-bit greyscale PNG or a PGM (P2/P5)".to_string())
    };
    let (w, h, grey) = decoded?;
    if w == 0 || h == 0 {
        return Err(format!("the image is empty ({w} x {h} pixels)"));
    }
    Ok((w, h, grey))
}

/// Decodes a PNG held in memory (see [`read_grey`] for the channel rules).
pub(super) fn decode_png(bytes: &[u8]) -> Result<(usize, usize, Vec<u8>), String> {
    let mut decoder = png::Decoder::new(Cursor::new(bytes));
    // EXPAND: palette -> RGB(A), grey of 1/2/4 bits -> 8 bits (scaled), tRNS -> alpha channel.
    decoder.set_transformations(png::Transformations::EXPAND);
    let header = decoder.read_header_info().map_err(|e| format!("not a valid PNG: {e}"))?;
    if header.bit_depth == png::BitDepth::Sixteen {
        return Err("16-bit PNG is not supported; save the slice with 8 bits per channel".to_string());
    }
    let mut reader = decoder.read_info().map_err(|e| format!("not a valid PNG: {e}"))?;
    let (color, depth) = reader.output_color_type();
    if depth != png::BitDepth::Eight {
        return Err(format!("unsupported PNG bit depth {depth:?}; save the slice with 8 bits per channel"));
    }
    let size = reader.output_buffer_size().ok_or_else(|| "PNG image too large for this machine".to_string())?;
    let mut buf = vec![0u8; size];
    let info = reader.next_frame(&mut buf).map_err(|e| format!("corrupt or truncated PNG data: {e}"))?;
    let (w, h) = (info.width as usize, info.height as usize);
    let channels = color.samples();
    let mut grey = Vec::with_capacity(w * h);
    for row in buf[..info.buffer_size()].chunks_exact(info.line_size) {
        for px in row[..w * channels].chunks_exact(channels) {
            grey.push(match color {
                png::ColorType::Grayscale | png::ColorType::GrayscaleAlpha => px[0],
                _ => luma(px[0], px[1], px[2]),
            });
        }
    }
    Ok((w, h, grey))
}

/// Integer Rec. 601 luma of an 8-bit RGB triple, rounded; `luma(v, v, v) == v`.
pub(super) fn luma(r: u8, g: u8, b: u8) -> u8 {
    ((299 * r as u32 + 587 * g as u32 + 114 * b as u32 + 500) / 1000) as u8
}

/// Byte cursor over a PGM file.
pub(super) struct Pgm<'a> {
    bytes: &'a [u8],
    pos: usize,
}

impl Pgm<'_> {
    /// Skips whitespace and `#` comments (to the end of the line).
    fn skip_blank(&mut self) {
        while let Some(&b) = self.bytes.get(self.pos) {
            if b == b'#' {
                while let Some(&c) = self.bytes.get(self.pos) {
                    if c == b'\n' || c == b'\r' {
                        break;
                    }
                    self.pos += 1;
                }
            } else if b.is_ascii_whitespace() {
                self.pos += 1;
            } else {
                break;
            }
        }
    }

    /// Reads the next decimal number; `what` names it in errors.
    fn number(&mut self, what: &str) -> Result<u64, String> {
        self.skip_blank();
        let start = self.pos;
        let mut v: u64 = 0;
        while let Some(&b) = self.bytes.get(self.pos) {
            if !b.is_ascii_digit() {
                break;
            }
            v = v.saturating_mul(10).saturating_add((b - b'0') as u64);
            self.pos += 1;
        }
        if self.pos == start {
            return Err(match self.bytes.get(self.pos) {
                None => format!("PGM truncated: the file ends before the {what}"),
                Some(&b) => format!("malformed PGM: expected the {what}, found byte 0x{b:02x}"),
            });
        }
        if let Some(&b) = self.bytes.get(self.pos)
            && !b.is_ascii_whitespace()
            && b != b'#'
        {
            return Err(format!("malformed PGM: the {what} is followed by byte 0x{b:02x}"));
        }
        Ok(v)
    }
}

/// Decodes a PGM (P2 or P5) held in memory (see [`read_grey`]).
pub(super) fn decode_pgm(bytes: &[u8]) -> Result<(usize, usize, Vec<u8>), String> {
    let binary = bytes[1] == b'5';
    let mut p = Pgm { bytes, pos: 2 };
    match bytes.get(2) {
        Some(b) if b.is_ascii_whitespace() || *b == b'#' => {}
        None => return Err("PGM truncated: the file ends after the magic number".to_string()),
        Some(_) => {
            return Err("malformed PGM: the magic number is not followed by whitespace".to_string());
        }
    }
    let w = p.number("width")?;
    let h = p.number("height")?;
    let maxval = p.number("maxval")?;
    if maxval == 0 {
        return Err("malformed PGM: maxval is 0".to_string());
    }
    if maxval > 255 {
        return Err(format!("16-bit PGM (maxval {maxval} > 255) is not supported; save the slice with 8 bits"));
    }
    let (w, h) = (w as usize, h as usize);
    let n = w.checked_mul(h).ok_or_else(|| format!("malformed PGM: {w} x {h} pixels is too large"))?;
    let scale = |v: u64| -> u8 { if maxval == 255 { v as u8 } else { ((v * 255 + maxval / 2) / maxval) as u8 } };
    let mut grey = Vec::with_capacity(n.min(bytes.len()));
    if binary {
        // Exactly one whitespace byte separates maxval from the raster.
        match bytes.get(p.pos) {
            Some(b) if b.is_ascii_whitespace() => p.pos += 1,
            Some(_) => {
                return Err("malformed PGM: maxval is not followed by whitespace".to_string());
            }
            None => {}
        }
        let raster = bytes.get(p.pos..).unwrap_or(&[]);
        if raster.len() < n {
            return Err(format!("PGM truncated: expected {n} bytes of pixels ({w} x {h}), found {}", raster.len()));
        }
        for (i, &v) in raster[..n].iter().enumerate() {
            if v as u64 > maxval {
                return Err(format!("malformed PGM: pixel {i} = {v} exceeds maxval {maxval}"));
            }
            grey.push(scale(v as u64));
        }
    } else {
        for i in 0..n {
            let v = p.number(&format!("pixel {i} of {n} ({w} x {h})"))?;
            if v > maxval {
                return Err(format!("malformed PGM: pixel {i} = {v} exceeds maxval {maxval}"));
            }
            grey.push(scale(v));
        }
    }
    Ok((w, h, grey))
}
