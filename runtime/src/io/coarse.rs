//! Volume files whose fields load at a coarse level (previews): the
//! halving itself is [`crate::field::coarse`]'s.
//!
//! [`coarse_file`] wraps an open [`VolumeFile`] so that each field loads
//! fine and is coarsened once, to its own level, when it is first loaded;
//! unread fields are never loaded, as before. The directory reports the
//! coarse extents, data window and mapping (active voxels: the fine count
//! over `8^k`, an estimate until loaded). A coarsened field carries the
//! metadata entry [`LEVEL_KEY`] with its level. [`auto_level`] picks the
//! level whose voxels are about one pixel at the field's distance.

use glam::DVec3;

use crate::field::coarse::{LEVEL_KEY, MAX_LEVEL, MIN_ORDER, coarse_boxes, coarse_mapping, coarsen};
use crate::field::{Field, FieldError, MetaValue};
use crate::io::{FieldDesc, FileError, FormatReader, VolumeFile};

/// [`auto_level`] keeps at least this many voxels on a field's shortest
/// axis.
pub const MIN_AUTO_VOXELS: u64 = 8;

/// A volume file whose fields load coarsened (see the module docs).
struct CoarseReader {
    inner: VolumeFile,
    levels: Vec<u32>,
    descs: Vec<FieldDesc>,
}

/// The directory entry of `desc`'s level `k`.
fn coarse_desc(desc: &FieldDesc, k: u32) -> Result<FieldDesc, FieldError> {
    let mut d = desc.clone();
    for _ in 0..k {
        let (ext_c, dw_c, s) = coarse_boxes(d.extents, d.data_window);
        d.mapping = coarse_mapping(&d.mapping, d.extents, ext_c, s)?;
        d.extents = ext_c;
        d.data_window = dw_c;
        d.block_order = d.block_order.map(|o| if o > MIN_ORDER { o - 1 } else { o });
    }
    d.active_voxels = desc.active_voxels.div_ceil(1u64 << (3 * k));
    if k > 0 {
        d.metadata.insert(LEVEL_KEY.into(), MetaValue::Int(k as i32));
    }
    Ok(d)
}

impl FormatReader for CoarseReader {
    fn fields(&self) -> &[FieldDesc] {
        &self.descs
    }

    fn load(&self, index: usize) -> Result<Field, FileError> {
        let fine = self.inner.load_index(index)?;
        let desc = &self.inner.fields()[index];
        coarsen(&fine, self.levels[index]).map_err(|e| {
            FileError::new(self.inner.path(), Some(&desc.full_name()), format!("coarse level: {e}"))
        })
    }

    fn bytes_read(&self) -> Option<u64> {
        self.inner.bytes_read()
    }
}

/// `file` with field `i` loading at level `level(desc_i)`. Unchanged when
/// every level is 0. The fine field stays cached inside the wrapper as
/// long as the returned file lives (callers drop the file after binding).
pub fn coarse_file(file: VolumeFile, level: impl Fn(&FieldDesc) -> u32) -> Result<VolumeFile, FileError> {
    let levels: Vec<u32> = file.fields().iter().map(level).collect();
    if levels.iter().all(|&k| k == 0) {
        return Ok(file);
    }
    let mut descs = Vec::with_capacity(levels.len());
    for (d, &k) in file.fields().iter().zip(&levels) {
        if k > MAX_LEVEL {
            return Err(FileError::new(
                file.path(),
                Some(&d.full_name()),
                format!("field level {k} is above the maximum {MAX_LEVEL}"),
            ));
        }
        descs.push(
            coarse_desc(d, k).map_err(|e| {
                FileError::new(file.path(), Some(&d.full_name()), format!("coarse level: {e}"))
            })?,
        );
    }
    let (path, format) = (file.path().to_path_buf(), file.format());
    Ok(VolumeFile::from_reader(&path, format, Box::new(CoarseReader { inner: file, levels, descs })))
}

/// How a scene load picks each field's level.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LevelChoice {
    /// The same level for every field.
    Fixed(u32),
    /// Per field, [`auto_level`] for the scene's camera.
    Auto,
}

/// A [`LevelChoice`] with the view [`auto_level`] needs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LevelPolicy {
    pub choice: LevelChoice,
    /// The camera position.
    pub eye: DVec3,
    /// A pixel's width over its distance: `2 tan(fov_x / 2) / width`.
    pub pixel_tan: f64,
}

impl LevelPolicy {
    /// The level for the field `desc` describes.
    pub fn level(&self, desc: &FieldDesc) -> u32 {
        match self.choice {
            LevelChoice::Fixed(k) => k,
            LevelChoice::Auto => auto_level(desc, self.eye, self.pixel_tan),
        }
    }
}

/// The level whose voxels are about one pixel wide where the field is:
/// `round(log2(footprint / voxel))`, clamped to `[0, MAX_LEVEL]` and so
/// that the shortest axis keeps [`MIN_AUTO_VOXELS`] voxels. `footprint` is
/// `pixel_tan` (a pixel's width over its distance: `2 tan(fov/2) / width`)
/// times the distance from `eye` to the centre of the field's world bounds
/// at time 0; `voxel` is the smallest world extent of a voxel (bounds over
/// voxel count, per axis).
pub fn auto_level(desc: &FieldDesc, eye: DVec3, pixel_tan: f64) -> u32 {
    let dw = desc.data_window;
    let Ok(n) = dw.size() else { return 0 };
    let (lo, hi) = desc.mapping.at(0.0, desc.extents).voxel_box_world_bounds(dw);
    let (lo, hi) = (DVec3::from(lo), DVec3::from(hi));
    let voxel = (0..3).map(|a| (hi[a] - lo[a]) / n[a] as f64).fold(f64::INFINITY, f64::min);
    let footprint = pixel_tan * (0.5 * (lo + hi) - eye).length();
    if !(voxel > 0.0 && footprint > voxel && footprint.is_finite()) {
        return 0;
    }
    let want = (footprint / voxel).log2().round() as u32;
    let shortest = n.iter().copied().min().unwrap_or(1);
    let mut cap = 0;
    while cap < MAX_LEVEL && shortest >> (cap + 1) >= MIN_AUTO_VOXELS {
        cap += 1;
    }
    want.min(cap)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::field::coarse::level_of;

    /// The sum of component 0 over the field's data window.
    fn sum(f: &Field) -> f64 {
        let dw = f.data_window();
        let mut s = 0.0;
        for k in dw.min[2]..=dw.max[2] {
            for j in dw.min[1]..=dw.max[1] {
                for i in dw.min[0]..=dw.max[0] {
                    s += f.voxel_f64([i, j, k], 0);
                }
            }
        }
        s
    }

    fn cloud64() -> std::path::PathBuf {
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/data/cloud64_density.vdb")
    }

    /// Through a file: the directory reports the coarse boxes, the loaded
    /// field matches them, and loading reads what the fine load reads.
    #[test]
    fn coarse_files_load_each_field_once_at_its_level() {
        let plain = VolumeFile::open(cloud64()).unwrap();
        let p0 = plain.bytes_read();
        let fine = plain.load_index(0).unwrap();
        let p1 = plain.bytes_read();
        let file = coarse_file(VolumeFile::open(cloud64()).unwrap(), |_| 2).unwrap();
        let c0 = file.bytes_read();
        let d = file.fields()[0].clone();
        let f = file.load_index(0).unwrap();
        assert_eq!((f.extents(), f.data_window(), &f.mapping), (d.extents, d.data_window, &d.mapping));
        assert_eq!(level_of(&f), 2);
        assert_eq!(
            f.data_window().size().unwrap(),
            fine.data_window().size().unwrap().map(|n| n.div_ceil(4))
        );
        assert!(std::sync::Arc::ptr_eq(&f, &file.load_index(0).unwrap()), "coarsened once, then cached");
        let reads = |a: Option<u64>, b: Option<u64>| a.zip(b).map(|(a, b)| b - a);
        assert_eq!(reads(c0, file.bytes_read()), reads(p0, p1), "the same bytes as a fine load");
        let fine_mean = sum(&fine) / fine.data_window().voxel_count().unwrap() as f64;
        let coarse_mean = sum(&f) / f.data_window().voxel_count().unwrap() as f64;
        assert!((fine_mean - coarse_mean).abs() < 1e-6 * fine_mean, "{fine_mean} vs {coarse_mean}");
        let same = coarse_file(VolumeFile::open(cloud64()).unwrap(), |_| 0).unwrap();
        assert_eq!(same.fields()[0].data_window, fine.data_window());
        assert!(coarse_file(VolumeFile::open(cloud64()).unwrap(), |_| MAX_LEVEL + 1).is_err());
    }

    /// cloud64 (voxel 1/64, 2.5 from the eye): a 256-pixel, 30-degree view
    /// has pixels of 0.0052 there (level 0); at 32 pixels they are 0.042,
    /// 2.7 voxels (level 1); at 4 pixels level 4 would be asked for, and
    /// the 8-voxel floor caps it at 3.
    #[test]
    fn auto_level_matches_voxels_to_pixels() {
        let file = VolumeFile::open(cloud64()).unwrap();
        let d = &file.fields()[0];
        let eye = DVec3::new(0.0, 0.0, 2.5);
        let tan = |w: f64| 2.0 * (15f64).to_radians().tan() / w;
        assert_eq!(auto_level(d, eye, tan(256.0)), 0);
        assert_eq!(auto_level(d, eye, tan(32.0)), 1);
        assert_eq!(auto_level(d, eye, tan(16.0)), 2);
        assert_eq!(auto_level(d, eye, tan(1.0)), 3);
    }
}
