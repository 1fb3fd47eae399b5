//! The output stage: files made from a finished film ([`proxy`]: proxy
//! geometry for layout, made from a field).
//!
//! Writing images: multi-channel EXR (f32 or f16) and an sRGB PNG quick
//! look. Both are written atomically: to a temporary file in the target's
//! directory, then renamed over the target, so an error never leaves a
//! half-written image under the final name.
//!
//! EXR output is deterministic (single-threaded compression, fixed channel
//! order, no timestamps), so identical films give byte-identical files.

pub mod denoise;
pub mod merge;
pub mod proxy;

use std::collections::BTreeMap;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::film::Film;

fn temp_path(path: &Path) -> PathBuf {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "image".into());
    path.with_file_name(format!(".{name}.tmp{}", std::process::id()))
}

/// Writes with `write` to a temp file, then renames it to `path`.
pub(crate) fn atomic(
    path: &Path,
    write: impl FnOnce(&mut BufWriter<std::fs::File>) -> Result<(), String>,
) -> Result<(), String> {
    let tmp = temp_path(path);
    let result = (|| {
        let f = std::fs::File::create(&tmp).map_err(|e| format!("cannot create {}: {e}", tmp.display()))?;
        let mut w = BufWriter::new(f);
        write(&mut w)?;
        w.flush().map_err(|e| e.to_string())?;
        w.into_inner().map_err(|e| e.to_string())?.sync_all().map_err(|e| e.to_string())?;
        std::fs::rename(&tmp, path).map_err(|e| format!("cannot rename to {}: {e}", path.display()))
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(|e| format!("{}: {e}", path.display()))
}

/// The header attribute describing the render: `render_id=HEX` (the
/// film's [`Film::render_id`]: crops merge only with crops of the same
/// render), then the summary's `key=value` figures when given
/// ([`merge::summary_attr`]). One attribute, because the EXR writer keeps
/// extra attributes in a hash map, whose order would make identical
/// renders write different files.
pub const RENDER_ATTR: &str = "nimbus/render";

/// Writes the film's channels ([`Film::channels`]) as one EXR layer.
pub fn write_exr(path: &Path, film: &Film, half: bool) -> Result<(), String> {
    write_exr_with(path, film, half, "")
}

/// [`write_exr`] with the render's summary figures (`key=value` words) in
/// the header's [`RENDER_ATTR`].
pub fn write_exr_with(path: &Path, film: &Film, half: bool, summary: &str) -> Result<(), String> {
    write_exr_of(path, film, half, summary, film.channels())
}

/// [`write_exr_with`] with the film's channels replaced by `channels`
/// (the denoised beauty's, [`denoise::channels`]), over the film's window.
pub fn write_exr_of(
    path: &Path,
    film: &Film,
    half: bool,
    summary: &str,
    channels: Vec<(String, Vec<f32>)>,
) -> Result<(), String> {
    let channels = channels
        .into_iter()
        .map(|(name, v)| {
            // The sample count stays f32: f16 is exact only up to 2048.
            let half = half && name != "sample_count";
            (name, v, half)
        })
        .collect();
    let render = format!("render_id={:016x} {summary}", film.render_id);
    let window = ExrWindow { display: film.display, origin: film.origin, size: [film.width, film.height] };
    write_exr_channels(path, window, channels, Some(render.trim_end()))
}

/// Where an EXR's pixels lie: its data window (`origin`, `size`) inside
/// its display window (`display`, from 0).
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct ExrWindow {
    pub display: [u32; 2],
    pub origin: [u32; 2],
    pub size: [u32; 2],
}

/// Writes channels `(name, values, as f16)` over `window` as one EXR
/// layer, with `render` as its [`RENDER_ATTR`].
pub(crate) fn write_exr_channels(
    path: &Path,
    window: ExrWindow,
    channels: Vec<(String, Vec<f32>, bool)>,
    render: Option<&str>,
) -> Result<(), String> {
    use exr::prelude::*;
    let channels: Vec<AnyChannel<FlatSamples>> = channels
        .into_iter()
        .map(|(name, v, half)| {
            let samples = if half {
                FlatSamples::F16(v.into_iter().map(f16::from_f32).collect())
            } else {
                FlatSamples::F32(v)
            };
            AnyChannel::new(name.as_str(), samples)
        })
        .collect();
    let size = (window.size[0] as usize, window.size[1] as usize);
    let layer_attributes = LayerAttributes {
        layer_position: Vec2(window.origin[0] as i32, window.origin[1] as i32),
        ..Default::default()
    };
    let layer = Layer::new(
        size,
        layer_attributes,
        Encoding::SMALL_LOSSLESS,
        AnyChannels::sort(SmallVec::from_vec(channels)),
    );
    let display = (window.display[0] as usize, window.display[1] as usize);
    let mut attributes = ImageAttributes::new(IntegerBounds::new((0, 0), display));
    if let Some(v) = render {
        let text =
            Text::new_or_none(v).ok_or_else(|| format!("attribute {RENDER_ATTR} is not plain text"))?;
        attributes.other.insert(Text::from(RENDER_ATTR), AttributeValue::Text(text));
    }
    let image = Image { attributes, layer_data: layer };
    atomic(path, |w| image.write().non_parallel().to_buffered(w).map_err(|e| e.to_string()))
}

/// The sRGB transfer function of a linear value clamped to [0, 1].
pub fn srgb8(x: f32) -> u8 {
    let x = if x.is_finite() { x.clamp(0.0, 1.0) } else { 0.0 };
    let s = if x <= 0.0031308 { 12.92 * x } else { 1.055 * x.powf(1.0 / 2.4) - 0.055 };
    (s * 255.0 + 0.5) as u8
}

/// Writes the beauty as an 8-bit sRGB PNG (clamped): [`encode_png`]'s
/// bytes.
pub fn write_png(path: &Path, film: &Film) -> Result<(), String> {
    let bytes = encode_png(film, png::Compression::Balanced)?;
    atomic(path, |w| w.write_all(&bytes).map_err(|e| e.to_string()))
}

/// The beauty as the bytes of an 8-bit sRGB PNG (clamped): as
/// [`write_png`] writes it with `Balanced` compression (also the Python
/// package's `Image._repr_png_`), and with `Fast` for `nimbus serve`, which
/// sends one after every pass.
pub fn encode_png(film: &Film, compression: png::Compression) -> Result<Vec<u8>, String> {
    encode_png_rgb(film.width, film.height, &film.beauty_rgb(), compression)
}

/// Writes `rgb` (`width * height` linear triples, row by row; a denoised
/// beauty) as [`write_png`] writes a film.
pub fn write_png_rgb(path: &Path, width: u32, height: u32, rgb: &[[f32; 3]]) -> Result<(), String> {
    let bytes = encode_png_rgb(width, height, rgb, png::Compression::Balanced)?;
    atomic(path, |w| w.write_all(&bytes).map_err(|e| e.to_string()))
}

fn encode_png_rgb(
    width: u32,
    height: u32,
    rgb: &[[f32; 3]],
    compression: png::Compression,
) -> Result<Vec<u8>, String> {
    let data: Vec<u8> = rgb.iter().flat_map(|p| p.map(srgb8)).collect();
    let mut bytes = Vec::new();
    let mut enc = png::Encoder::new(&mut bytes, width, height);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    enc.set_source_srgb(png::SrgbRenderingIntent::Perceptual);
    enc.set_compression(compression);
    let mut wr = enc.write_header().map_err(|e| e.to_string())?;
    wr.write_image_data(&data).map_err(|e| e.to_string())?;
    wr.finish().map_err(|e| e.to_string())?;
    Ok(bytes)
}

/// `(width, height, [(channel name, values)])`.
pub type ExrChannels = (usize, usize, Vec<(String, Vec<f32>)>);

/// Reads every channel of an EXR's first layer: `(width, height, [(name,
/// values)])` of its data window, names sorted as stored.
pub fn read_exr_channels(path: &Path) -> Result<ExrChannels, String> {
    let img = read_exr(path)?;
    let [w, h] = img.window.size;
    Ok((w as usize, h as usize, img.channels.into_iter().map(|(n, v, _)| (n, v)).collect()))
}

/// One EXR's first layer: its window, channels `(name, values, stored as
/// f16)` and text attributes.
pub struct ExrImage {
    pub window: ExrWindow,
    pub channels: Vec<(String, Vec<f32>, bool)>,
    pub attrs: BTreeMap<String, String>,
}

/// Reads an EXR's first layer with its windows and text attributes.
pub fn read_exr(path: &Path) -> Result<ExrImage, String> {
    use exr::prelude::*;
    let img = read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .first_valid_layer()
        .all_attributes()
        .from_file(path)
        .map_err(|e| format!("{}: {e}", path.display()))?;
    let bad = |what: &str| format!("{}: {what}", path.display());
    let dw = img.attributes.display_window;
    if dw.position.x() != 0 || dw.position.y() != 0 {
        return Err(bad("display window does not start at 0, 0 (not a Nimbus render)"));
    }
    let pos = img.layer_data.attributes.layer_position;
    let size = img.layer_data.size;
    let to_u32 = |v: i64, what: &str| u32::try_from(v).map_err(|_| bad(&format!("{what} {v} out of range")));
    let window = ExrWindow {
        display: [
            to_u32(dw.size.x() as i64, "display width")?,
            to_u32(dw.size.y() as i64, "display height")?,
        ],
        origin: [to_u32(pos.x() as i64, "data window x")?, to_u32(pos.y() as i64, "data window y")?],
        size: [to_u32(size.x() as i64, "data width")?, to_u32(size.y() as i64, "data height")?],
    };
    let channels = img
        .layer_data
        .channel_data
        .list
        .iter()
        .map(|c| {
            let half = matches!(c.sample_data, FlatSamples::F16(_));
            (c.name.to_string(), c.sample_data.values_as_f32().collect(), half)
        })
        .collect();
    // A single-part file has one header; the reader files attributes it
    // does not know under the layer.
    let attrs = img
        .attributes
        .other
        .iter()
        .chain(&img.layer_data.attributes.other)
        .filter_map(|(k, v)| match v {
            AttributeValue::Text(t) => Some((k.to_string(), t.to_string())),
            _ => None,
        })
        .collect();
    Ok(ExrImage { window, channels, attrs })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn srgb_endpoints() {
        assert_eq!(srgb8(0.0), 0);
        assert_eq!(srgb8(1.0), 255);
        assert_eq!(srgb8(2.0), 255);
        assert_eq!(srgb8(f32::NAN), 0);
        // 18% grey encodes to about 118.
        assert_eq!(srgb8(0.18), 118);
    }
}
