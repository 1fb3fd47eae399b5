//! A decoder for blosc1 frames, the codec OpenVDB uses by default.
//!
//! OpenVDB (`io/Compression.cc`, `bloscToStream`) calls
//! `blosc_compress_ctx(9, shuffle=1, typesize=4, n, .., "lz4", blocksize=n, 1)`:
//! the LZ4 codec (not blosclz) with the byte-shuffle filter. We decode the
//! general blosc1 frame so that other writers' choices also read:
//!
//! ```text
//! 0  u8  version          1  u8 versionlz     2 u8 flags     3 u8 typesize
//! 4  u32 nbytes (uncompressed)   8 u32 blocksize   12 u32 cbytes (whole frame)
//! flags: 0x1 byte shuffle, 0x2 memcpyed (raw copy follows the header),
//!        0x4 bit shuffle, 0x10 "don't split", bits 5..7 codec (0 blosclz,
//!        1 lz4/lz4hc, 2 snappy, 3 zlib, 4 zstd)
//! then (unless memcpyed) nblocks u32 offsets of the blocks from frame start;
//! each block is nsplits streams of (i32 csize, csize bytes), a stream whose
//! csize equals its decoded size being stored raw.
//! ```
//!
//! A block is split into `typesize` streams when the "don't split" flag is
//! clear, `typesize <= 16`, `blocksize / typesize >= 128` and the block is not
//! the short last one (c-blosc 1.x `blosc_d`). Codecs other than LZ4 and zlib
//! and the bit-shuffle filter are reported as unsupported, never guessed.
//!
//! Invariant: the output is exactly `expected` bytes; every offset and size in
//! the frame is checked against the frame length before use.

use std::io::Read;

const HEADER: usize = 16;
const MAX_SPLITS: usize = 16;
const MIN_BUFFERSIZE: usize = 128;

/// Decodes one blosc1 frame into exactly `expected` bytes.
pub(crate) fn decompress(frame: &[u8], expected: usize) -> Result<Vec<u8>, String> {
    if frame.len() < HEADER {
        return Err(format!("blosc frame of {} bytes is shorter than its 16-byte header", frame.len()));
    }
    let version = frame[0];
    let flags = frame[2];
    let typesize = frame[3] as usize;
    let le32 =
        |at: usize| u32::from_le_bytes([frame[at], frame[at + 1], frame[at + 2], frame[at + 3]]) as usize;
    let nbytes = le32(4);
    let blocksize = le32(8);
    let cbytes = le32(12);
    if version == 0 || version > 3 {
        return Err(format!("blosc frame has unknown format version {version}"));
    }
    if nbytes != expected {
        return Err(format!("blosc frame holds {nbytes} bytes but {expected} were expected"));
    }
    if cbytes > frame.len() || cbytes < HEADER {
        return Err(format!(
            "blosc frame claims {cbytes} compressed bytes but the chunk has {}",
            frame.len()
        ));
    }
    let frame = &frame[..cbytes];
    if flags & 0x2 != 0 {
        // memcpyed: the data follows the header uncompressed.
        if HEADER + nbytes > frame.len() {
            return Err(format!("blosc raw frame holds {} bytes, needs {nbytes}", frame.len() - HEADER));
        }
        return Ok(frame[HEADER..HEADER + nbytes].to_vec());
    }
    if nbytes == 0 {
        return Ok(Vec::new());
    }
    if typesize == 0 {
        return Err("blosc frame has type size 0".to_owned());
    }
    if blocksize == 0 {
        return Err("blosc frame has block size 0".to_owned());
    }
    if flags & 0x4 != 0 {
        return Err("blosc bit-shuffle filter is not supported (OpenVDB writes byte shuffle)".to_owned());
    }
    let codec = (flags >> 5) & 0x7;
    if codec != 1 && codec != 3 {
        let name = match codec {
            0 => "blosclz",
            2 => "snappy",
            4 => "zstd",
            _ => "unknown",
        };
        return Err(format!("blosc codec {codec} ({name}) is not supported; OpenVDB writes lz4"));
    }
    let shuffle = flags & 0x1 != 0 && typesize > 1;
    let dont_split = flags & 0x10 != 0;
    let nblocks = nbytes.div_ceil(blocksize);
    let starts_end = HEADER + nblocks * 4;
    if starts_end > frame.len() {
        return Err(format!("blosc frame is too short for its {nblocks} block offsets"));
    }
    let mut out = vec![0u8; nbytes];
    let mut tmp = vec![0u8; blocksize.min(nbytes)];
    for b in 0..nblocks {
        let start = le32(HEADER + b * 4);
        let bsize = if b + 1 == nblocks { nbytes - b * blocksize } else { blocksize };
        let leftover = bsize < blocksize;
        let nsplits =
            if !dont_split && typesize <= MAX_SPLITS && bsize / typesize >= MIN_BUFFERSIZE && !leftover {
                typesize
            } else {
                1
            };
        let neblock = bsize / nsplits;
        let dest = &mut out[b * blocksize..b * blocksize + bsize];
        let target: &mut [u8] = if shuffle { &mut tmp[..bsize] } else { dest };
        let mut src = start;
        for s in 0..nsplits {
            if src < starts_end || src + 4 > frame.len() {
                return Err(format!("blosc block {b} starts at {src}, outside the frame"));
            }
            let csize = i32::from_le_bytes([frame[src], frame[src + 1], frame[src + 2], frame[src + 3]]);
            src += 4;
            let csize = usize::try_from(csize)
                .map_err(|_| format!("blosc block {b} stream {s} has negative size {csize}"))?;
            if csize > frame.len() - src {
                return Err(format!("blosc block {b} stream {s} of {csize} bytes runs past the frame"));
            }
            let input = &frame[src..src + csize];
            let output = &mut target[s * neblock..(s + 1) * neblock];
            if csize == neblock {
                output.copy_from_slice(input);
            } else {
                let n = match codec {
                    1 => lz4_flex::block::decompress_into(input, output)
                        .map_err(|e| format!("blosc block {b}: corrupt lz4 data: {e}"))?,
                    _ => zlib_into(input, output)
                        .map_err(|e| format!("blosc block {b}: corrupt zlib data: {e}"))?,
                };
                if n != neblock {
                    return Err(format!("blosc block {b} decoded to {n} bytes, expected {neblock}"));
                }
            }
            src += csize;
        }
        if shuffle {
            unshuffle(typesize, &tmp[..bsize], dest);
        }
    }
    Ok(out)
}

/// Inverts blosc's byte shuffle: byte `j` of element `i` was stored at
/// `j * n + i` (n = whole elements in the block); trailing bytes that do not
/// fill an element were stored unshuffled.
fn unshuffle(typesize: usize, src: &[u8], dest: &mut [u8]) {
    let n = src.len() / typesize;
    for i in 0..n {
        for j in 0..typesize {
            dest[i * typesize + j] = src[j * n + i];
        }
    }
    let tail = n * typesize;
    dest[tail..].copy_from_slice(&src[tail..]);
}

fn zlib_into(input: &[u8], output: &mut [u8]) -> std::io::Result<usize> {
    let mut d = flate2::read::ZlibDecoder::new(input);
    let mut n = 0;
    while n < output.len() {
        let k = d.read(&mut output[n..])?;
        if k == 0 {
            break;
        }
        n += k;
    }
    Ok(n)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shuffle(typesize: usize, src: &[u8]) -> Vec<u8> {
        let n = src.len() / typesize;
        let mut d = src.to_vec();
        for i in 0..n {
            for j in 0..typesize {
                d[j * n + i] = src[i * typesize + j];
            }
        }
        d
    }

    /// Builds a frame the way c-blosc does, with one or more blocks.
    fn frame(data: &[u8], typesize: usize, blocksize: usize, split: bool) -> Vec<u8> {
        let nblocks = data.len().div_ceil(blocksize);
        let mut body = Vec::new();
        let mut starts = Vec::new();
        let head = HEADER + 4 * nblocks;
        for (b, block) in data.chunks(blocksize).enumerate() {
            starts.push((head + body.len()) as u32);
            let leftover = block.len() < blocksize;
            let nsplits =
                if split && block.len() / typesize >= MIN_BUFFERSIZE && !leftover { typesize } else { 1 };
            let sh = shuffle(typesize, block);
            for s in sh.chunks(block.len() / nsplits) {
                // Alternate raw and lz4 streams to cover both paths.
                let c = if b % 2 == 0 { lz4_flex::block::compress(s) } else { s.to_vec() };
                body.extend_from_slice(&(c.len() as i32).to_le_bytes());
                body.extend_from_slice(&c);
            }
        }
        let flags = 0x1 | (1 << 5) | if split { 0 } else { 0x10 };
        let mut f = vec![2, 1, flags, typesize as u8];
        f.extend_from_slice(&(data.len() as u32).to_le_bytes());
        f.extend_from_slice(&(blocksize as u32).to_le_bytes());
        f.extend_from_slice(&((head + body.len()) as u32).to_le_bytes());
        for s in starts {
            f.extend_from_slice(&s.to_le_bytes());
        }
        f.extend_from_slice(&body);
        f
    }

    fn data(n: usize) -> Vec<u8> {
        (0..n).map(|i| ((i * 7919) % 251) as u8 ^ ((i / 64) as u8)).collect()
    }

    #[test]
    fn multi_block_split_and_unsplit_frames_round_trip() {
        for (n, ts, bs, split) in
            [(4096, 4, 1024, true), (4099, 4, 1024, true), (3000, 6, 700, false), (100, 4, 4096, true)]
        {
            let d = data(n);
            let f = frame(&d, ts, bs, split);
            assert_eq!(decompress(&f, n).unwrap(), d, "n={n} ts={ts} bs={bs}");
        }
    }

    #[test]
    fn zlib_codec_frame() {
        use std::io::Write;
        let d = data(2048);
        let sh = shuffle(4, &d);
        let mut z = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::default());
        z.write_all(&sh).unwrap();
        let c = z.finish().unwrap();
        // One unsplit block (flag 0x10), codec 3 (zlib), byte shuffle.
        let mut f = vec![2, 1, 0x1 | 0x10 | (3 << 5), 4];
        f.extend_from_slice(&2048u32.to_le_bytes());
        f.extend_from_slice(&2048u32.to_le_bytes());
        f.extend_from_slice(&((HEADER + 4 + 4 + c.len()) as u32).to_le_bytes());
        f.extend_from_slice(&((HEADER + 4) as u32).to_le_bytes());
        f.extend_from_slice(&(c.len() as i32).to_le_bytes());
        f.extend_from_slice(&c);
        assert_eq!(decompress(&f, 2048).unwrap(), d);
        // A corrupt stream is an error, not a panic.
        let n = f.len();
        f[n - 3] ^= 0xff;
        assert!(decompress(&f, 2048).is_err());
    }

    #[test]
    fn memcpyed_frame_and_errors() {
        let d = data(40);
        let mut f = vec![2, 1, 0x2, 4];
        f.extend_from_slice(&40u32.to_le_bytes());
        f.extend_from_slice(&40u32.to_le_bytes());
        f.extend_from_slice(&56u32.to_le_bytes());
        f.extend_from_slice(&d);
        assert_eq!(decompress(&f, 40).unwrap(), d);
        assert!(decompress(&f, 41).unwrap_err().contains("41 were expected"));
        assert!(decompress(&f[..50], 40).unwrap_err().contains("claims 56"));
        let mut g = frame(&data(512), 4, 512, true);
        g[2] = (g[2] & 0x1f) | (4 << 5);
        assert!(decompress(&g, 512).unwrap_err().contains("zstd"));
    }
}
