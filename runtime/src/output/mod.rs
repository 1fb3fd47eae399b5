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

pub mod proxy;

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

/// Writes the film's channels ([`Film::channels`]) as one EXR layer.
pub fn write_exr(path: &Path, film: &Film, half: bool) -> Result<(), String> {
    use exr::prelude::*;
    let size = (film.width as usize, film.height as usize);
    let channels: Vec<AnyChannel<FlatSamples>> = film
        .channels()
        .into_iter()
        .map(|(name, v)| {
            // The sample count stays f32: f16 is exact only up to 2048.
            let samples = if half && name != "sample_count" {
                FlatSamples::F16(v.into_iter().map(f16::from_f32).collect())
            } else {
                FlatSamples::F32(v)
            };
            AnyChannel::new(name.as_str(), samples)
        })
        .collect();
    let layer = Layer::new(
        size,
        LayerAttributes::default(),
        Encoding::SMALL_LOSSLESS,
        AnyChannels::sort(SmallVec::from_vec(channels)),
    );
    let image = Image::from_layer(layer);
    atomic(path, |w| image.write().non_parallel().to_buffered(w).map_err(|e| e.to_string()))
}

/// The sRGB transfer function of a linear value clamped to [0, 1].
pub fn srgb8(x: f32) -> u8 {
    let x = if x.is_finite() { x.clamp(0.0, 1.0) } else { 0.0 };
    let s = if x <= 0.0031308 { 12.92 * x } else { 1.055 * x.powf(1.0 / 2.4) - 0.055 };
    (s * 255.0 + 0.5) as u8
}

/// Writes the beauty as an 8-bit sRGB PNG (clamped).
pub fn write_png(path: &Path, film: &Film) -> Result<(), String> {
    let mut data = Vec::with_capacity(film.width as usize * film.height as usize * 3);
    for y in 0..film.height {
        for x in 0..film.width {
            data.extend(film.rgb(x, y).map(srgb8));
        }
    }
    atomic(path, |w| {
        let mut enc = png::Encoder::new(w, film.width, film.height);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_source_srgb(png::SrgbRenderingIntent::Perceptual);
        let mut wr = enc.write_header().map_err(|e| e.to_string())?;
        wr.write_image_data(&data).map_err(|e| e.to_string())?;
        wr.finish().map_err(|e| e.to_string())
    })
}

/// `(width, height, [(channel name, values)])`.
pub type ExrChannels = (usize, usize, Vec<(String, Vec<f32>)>);

/// Reads every channel of an EXR's first layer: `(width, height, [(name,
/// values)])`, names sorted as stored.
pub fn read_exr_channels(path: &Path) -> Result<ExrChannels, String> {
    use exr::prelude::*;
    let img = read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .first_valid_layer()
        .all_attributes()
        .from_file(path)
        .map_err(|e| format!("{}: {e}", path.display()))?;
    let size = img.layer_data.size;
    let ch = img
        .layer_data
        .channel_data
        .list
        .iter()
        .map(|c| (c.name.to_string(), c.sample_data.values_as_f32().collect()))
        .collect();
    Ok((size.width(), size.height(), ch))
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
