//! PNG files read and written in the core (the `png` crate), so that a
//! conversion from the command line pays neither Pillow's import nor its
//! encoder.
//!
//! The reader gives what `spheremap.images.load_image` gives through
//! Pillow, byte for byte: 8-bit RGB or RGBA rows, row 0 at the top; grey
//! copied to three channels; palette and low-bit images expanded; a
//! palette's `tRNS` becomes alpha, while the single transparent colour of
//! a grey or RGB image is dropped (Pillow keeps such images RGB). It
//! declines ([`Decoded::Declined`]) what it does not give the same way (16-bit
//! samples) and what it cannot read, and the caller then goes to Pillow,
//! which has the final word and the error message.
//!
//! A file whose header declares more pixels than the caller allows
//! ([`decode_limited`], [`MAX_PIXELS`] by default) is refused from its
//! header, before anything is allocated: a small file can declare a huge
//! image (a decompression bomb). Every buffer of the size the header gives
//! is allocated fallibly ([`Decoded::OutOfMemory`]).
//!
//! The writer takes 8-bit RGB or RGBA rows, or float32 ones quantised as
//! `spheremap.images.to_uint8` does (NaN as 0, clipped to [0, 1], times
//! 255, rounded half to even).

use std::io::Cursor;

/// A decoded image, or the reason the caller should read it another way.
#[derive(Debug)]
pub enum Decoded {
    /// `height * width * channels` bytes, channels 3 or 4.
    Image { width: usize, height: usize, channels: usize, data: Vec<u8> },
    /// Not an image this reader gives as Pillow would (the reason, for tests).
    Declined(String),
    /// The header declares more than the caller's `max_pixels`.
    TooManyPixels { width: usize, height: usize, max_pixels: u64 },
    /// A buffer for the decoded image could not be allocated (bytes asked for).
    OutOfMemory(usize),
}

/// The most pixels [`decode`] reads: Pillow's `DecompressionBombError`
/// threshold (twice its `Image.MAX_IMAGE_PIXELS`, 89,478,485, a 1 GB
/// 24-bit image / 3 = 2^30 / 4 / 3), so that a file Pillow refuses is
/// refused here too.
pub const MAX_PIXELS: u64 = 2 * (1024 * 1024 * 1024 / 4 / 3);

/// The most memory the reader allocates for one image; larger ones are declined.
pub const READ_LIMIT_BYTES: usize = 1 << 30;

/// Read a PNG file's bytes (see the module notes for what is declined), of
/// at most [`MAX_PIXELS`] pixels.
pub fn decode(bytes: &[u8]) -> Decoded {
    decode_limited(bytes, MAX_PIXELS)
}

/// [`decode`], refusing ([`Decoded::TooManyPixels`]) a header that declares
/// more than `max_pixels` pixels.
pub fn decode_limited(bytes: &[u8], max_pixels: u64) -> Decoded {
    match decode_inner(bytes, max_pixels) {
        Ok(image) => image,
        Err(reason) => Decoded::Declined(reason),
    }
}

fn decode_inner(bytes: &[u8], max_pixels: u64) -> Result<Decoded, String> {
    // The header alone first: its size is checked before the decoder
    // allocates anything for the image.
    if let Some((width, height)) = header_size(bytes) {
        if width as u64 * height as u64 > max_pixels {
            return Ok(Decoded::TooManyPixels { width: width as usize, height: height as usize, max_pixels });
        }
    }
    let mut decoder = png::Decoder::new_with_limits(Cursor::new(bytes), png::Limits { bytes: READ_LIMIT_BYTES });
    decoder.set_transformations(png::Transformations::EXPAND);
    let mut reader = decoder.read_info().map_err(|e| e.to_string())?;
    let (source_color, source_depth, has_trns) = {
        let info = reader.info();
        (info.color_type, info.bit_depth, info.trns.is_some())
    };
    if source_depth == png::BitDepth::Sixteen {
        return Ok(Decoded::Declined("16-bit samples".into()));
    }
    let (color, depth) = reader.output_color_type();
    if depth != png::BitDepth::Eight {
        return Ok(Decoded::Declined(format!("{depth:?} output samples")));
    }
    let size = reader.output_buffer_size().ok_or("the image is too large")?;
    let Ok(mut buf) = crate::memory::filled(size, 0u8) else { return Ok(Decoded::OutOfMemory(size)) };
    let frame = reader.next_frame(&mut buf).map_err(|e| e.to_string())?;
    let (width, height) = (frame.width as usize, frame.height as usize);
    let line = frame.line_size;
    let in_channels = color.samples();
    // Pillow keeps a grey or RGB image's transparent colour as metadata, not alpha.
    let drop_alpha = has_trns && matches!(source_color, png::ColorType::Grayscale | png::ColorType::Rgb);
    let channels = match color {
        png::ColorType::Grayscale | png::ColorType::Rgb => 3,
        png::ColorType::GrayscaleAlpha | png::ColorType::Rgba if drop_alpha => 3,
        png::ColorType::GrayscaleAlpha | png::ColorType::Rgba => 4,
        png::ColorType::Indexed => return Ok(Decoded::Declined("palette not expanded".into())),
    };
    if line < width * in_channels {
        return Err("short decoded rows".into());
    }
    let Ok(mut data) = crate::memory::filled(width * height * channels, 0u8) else {
        return Ok(Decoded::OutOfMemory(width * height * channels));
    };
    for (row_out, row_in) in data.chunks_exact_mut(width * channels).zip(buf.chunks(line)) {
        let row_in = &row_in[..width * in_channels];
        match (in_channels, channels) {
            (3, 3) | (4, 4) => row_out.copy_from_slice(row_in),
            (4, 3) => {
                for (o, i) in row_out.chunks_exact_mut(3).zip(row_in.chunks_exact(4)) {
                    o.copy_from_slice(&i[..3]);
                }
            }
            (1, 3) => {
                for (o, &g) in row_out.chunks_exact_mut(3).zip(row_in) {
                    o.fill(g);
                }
            }
            (2, 4) => {
                for (o, i) in row_out.chunks_exact_mut(4).zip(row_in.chunks_exact(2)) {
                    o[..3].fill(i[0]);
                    o[3] = i[1];
                }
            }
            (2, 3) => {
                for (o, i) in row_out.chunks_exact_mut(3).zip(row_in.chunks_exact(2)) {
                    o.fill(i[0]);
                }
            }
            _ => return Err(format!("{in_channels} decoded channels")),
        }
    }
    Ok(Decoded::Image { width, height, channels, data })
}

/// The (width, height) a PNG file's IHDR declares, if the file starts
/// with the signature and an IHDR chunk.
fn header_size(bytes: &[u8]) -> Option<(u32, u32)> {
    const SIGNATURE: &[u8] = b"\x89PNG\r\n\x1a\n";
    let ihdr = bytes.strip_prefix(SIGNATURE)?;
    if ihdr.get(4..8)? != b"IHDR" {
        return None;
    }
    let word = |at: usize| Some(u32::from_be_bytes(ihdr.get(at..at + 4)?.try_into().ok()?));
    Some((word(8)?, word(12)?))
}

/// A float sample as `to_uint8` makes it: NaN as 0, clipped to [0, 1], times 255, half to even.
#[inline]
pub fn quantize(v: f32) -> u8 {
    if v.is_nan() {
        return 0;
    }
    // Adding and subtracting 2^23 rounds 0..=255 to an integer, ties to even,
    // in the default rounding mode: `round_ties_even` is a call to libm's
    // `rintf` on the x86-64 baseline.
    const SHIFT: f32 = 8388608.0;
    ((v.clamp(0.0, 1.0) * 255.0 + SHIFT) - SHIFT) as u8
}

/// Float32 samples quantised into bytes (`out.len() == values.len()`).
pub fn quantize_into(values: &[f32], out: &mut [u8]) {
    for (o, &v) in out.iter_mut().zip(values) {
        *o = quantize(v);
    }
}

/// Why [`encode`] wrote no file.
#[derive(Debug, PartialEq, Eq)]
pub enum EncodeError {
    /// The arguments do not describe an image a PNG holds (the reason).
    Invalid(String),
    /// A buffer of the file (or a row of it) could not be allocated.
    OutOfMemory(crate::memory::OutOfMemory),
}

impl core::fmt::Display for EncodeError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            EncodeError::Invalid(reason) => f.write_str(reason),
            EncodeError::OutOfMemory(e) => write!(f, "{e} to encode the PNG"),
        }
    }
}

/// The bytes of one IDAT chunk, and of the encoder's buffer for it: the
/// file grows by this much at a time.
const IDAT_BYTES: usize = 1 << 20;

/// The file's bytes, grown fallibly: `Vec<u8>`'s own `Write` aborts the
/// process when it cannot grow. The first failure is kept (the encoder
/// sees an `io::Error`, and its own message is dropped for this one).
struct Sink {
    bytes: Vec<u8>,
    failed: Option<crate::memory::OutOfMemory>,
}

impl std::io::Write for Sink {
    fn write(&mut self, data: &[u8]) -> std::io::Result<usize> {
        if self.bytes.capacity() - self.bytes.len() < data.len() {
            // Doubling, as `Vec` grows, so that a file costs amortised O(1) a byte.
            let want = data.len().max(self.bytes.len());
            if let Err(e) = crate::memory::reserve(&mut self.bytes, want) {
                self.failed = Some(e);
                return Err(std::io::Error::new(std::io::ErrorKind::OutOfMemory, e));
            }
        }
        self.bytes.extend_from_slice(data);
        Ok(data.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

/// A PNG file of `height` rows of `width` pixels of `channels` (3 or 4)
/// bytes. `level` is zlib's scale: 0 stores, 1 is the fastest compressor
/// (fdeflate), 2 to 9 zlib's levels; every row's filter is chosen
/// adaptively but at 0.
///
/// The image is streamed through the encoder a row at a time into IDAT
/// chunks of at most [`IDAT_BYTES`], and the file grows fallibly, so that
/// no buffer of the image's size is made besides the file itself; a
/// failed allocation is [`EncodeError::OutOfMemory`], never an abort. (The
/// png crate's `write_image_data` compresses the whole image into a vector
/// of its own first.) The encoder's row buffers, three rows, are checked
/// for memory before it makes them.
pub fn encode(width: usize, height: usize, channels: usize, data: &[u8], level: u8) -> Result<Vec<u8>, EncodeError> {
    use std::io::Write;
    let invalid = |reason: String| Err(EncodeError::Invalid(reason));
    let color = match channels {
        3 => png::ColorType::Rgb,
        4 => png::ColorType::Rgba,
        _ => return invalid(format!("a PNG is written from 3 or 4 channels, got {channels}")),
    };
    if level > 9 {
        return invalid(format!("the compression level must be 0..9, got {level}"));
    }
    let expected = width.checked_mul(height).and_then(|n| n.checked_mul(channels));
    if expected != Some(data.len()) {
        return invalid(format!("{} bytes given for {width}x{height}x{channels}", data.len()));
    }
    let (w, h) = match (u32::try_from(width), u32::try_from(height)) {
        (Ok(w), Ok(h)) if w > 0 && h > 0 => (w, h),
        _ => return invalid(format!("a PNG's sides are 1..2^32-1 pixels, got {width}x{height}")),
    };
    let row = width * channels;
    // The stream writer's three rows, made with `vec!`: asked for (and
    // given back) here first, so that a row too wide for memory fails here.
    drop(crate::memory::with_capacity::<u8>(row.saturating_mul(3)).map_err(EncodeError::OutOfMemory)?);
    let mut sink = Sink {
        bytes: crate::memory::with_capacity(IDAT_BYTES.min(data.len() / 4) + 1024).map_err(EncodeError::OutOfMemory)?,
        failed: None,
    };
    let written = (|| -> Result<(), String> {
        let mut encoder = png::Encoder::new(&mut sink, w, h);
        encoder.set_color(color);
        encoder.set_depth(png::BitDepth::Eight);
        match level {
            0 => {
                encoder.set_compression(png::Compression::NoCompression);
                encoder.set_filter(png::Filter::NoFilter);
            }
            1 => encoder.set_compression(png::Compression::Fast),
            n => {
                encoder.set_deflate_compression(png::DeflateCompression::Level(n));
                encoder.set_filter(png::Filter::Adaptive);
            }
        }
        let mut writer = encoder.write_header().map_err(|e| e.to_string())?;
        let mut stream = writer.stream_writer_with_size(IDAT_BYTES.min(data.len() + 64)).map_err(|e| e.to_string())?;
        for line in data.chunks(row) {
            stream.write_all(line).map_err(|e| e.to_string())?;
        }
        stream.finish().map_err(|e| e.to_string())?;
        writer.finish().map_err(|e| e.to_string())
    })();
    match (written, sink.failed) {
        (_, Some(e)) => Err(EncodeError::OutOfMemory(e)),
        (Err(reason), None) => Err(EncodeError::Invalid(reason)),
        (Ok(()), None) => Ok(sink.bytes),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn image(width: usize, height: usize, channels: usize) -> Vec<u8> {
        (0..width * height * channels).map(|i| (i * 37 % 251) as u8).collect()
    }

    #[test]
    fn round_trip_every_level() {
        for channels in [3, 4] {
            let data = image(37, 11, channels);
            for level in 0..=9 {
                let file = encode(37, 11, channels, &data, level).unwrap();
                match decode(&file) {
                    Decoded::Image { width, height, channels: c, data: back } => {
                        assert_eq!((width, height, c), (37, 11, channels));
                        assert_eq!(back, data, "level {level}");
                    }
                    other => panic!("did not read its own file: {other:?}"),
                }
            }
        }
    }

    #[test]
    fn bad_arguments_are_errors() {
        assert!(encode(2, 2, 2, &[0; 8], 1).is_err());
        assert!(encode(2, 2, 3, &[0; 11], 1).is_err());
        assert!(encode(2, 2, 3, &[0; 12], 10).is_err());
        assert!(encode(0, 2, 3, &[], 1).is_err());
        assert!(encode(usize::MAX, 2, 3, &[0; 12], 1).is_err());
    }

    #[test]
    fn a_header_beyond_the_pixel_cap_is_refused_before_decoding() {
        let file = encode(40, 30, 3, &image(40, 30, 3), 1).unwrap();
        assert!(matches!(
            decode_limited(&file, 1199),
            Decoded::TooManyPixels { width: 40, height: 30, max_pixels: 1199 }
        ));
        assert!(matches!(decode_limited(&file, 1200), Decoded::Image { width: 40, height: 30, .. }));
        // A header that declares 20000x20000 over a few bytes of data.
        let mut bomb = file.clone();
        bomb[16..20].copy_from_slice(&20000u32.to_be_bytes());
        bomb[20..24].copy_from_slice(&20000u32.to_be_bytes());
        assert!(matches!(decode(&bomb), Decoded::TooManyPixels { width: 20000, height: 20000, .. }));
        assert_eq!(MAX_PIXELS, 178_956_970);
    }

    #[test]
    fn garbage_and_truncation_are_declined() {
        assert!(matches!(decode(b"not a png"), Decoded::Declined(_)));
        let file = encode(16, 16, 3, &image(16, 16, 3), 6).unwrap();
        for cut in [8, 33, file.len() / 2, file.len() - 13] {
            assert!(matches!(decode(&file[..cut]), Decoded::Declined(_)), "cut at {cut}");
        }
    }

    #[test]
    fn quantize_matches_to_uint8() {
        let cases = [
            (f32::NAN, 0),
            (f32::INFINITY, 255),
            (f32::NEG_INFINITY, 0),
            (-0.5, 0),
            (2.0, 255),
            (0.5, 128), // 127.5 rounds to even
            (0.25, 64), // 63.75
        ];
        for (v, want) in cases {
            assert_eq!(quantize(v), want, "{v}");
        }
        // every float32 from -0.01 to 1.01 in steps of 2^-20, the half-way
        // points among them, against libm's rounding
        let mut v = -0.01f32;
        while v < 1.01 {
            assert_eq!(quantize(v), (v.clamp(0.0, 1.0) * 255.0).round_ties_even() as u8, "{v}");
            v += 1.0 / (1 << 20) as f32;
        }
        for k in 0..=510u32 {
            let half = k as f32 / 2.0 / 255.0;
            assert_eq!(quantize(half), (half * 255.0).round_ties_even() as u8, "{half}");
        }
    }
}
