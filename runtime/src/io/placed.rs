//! Volume files placed by an object-to-world transform (a scene's
//! `[[volumes]] transform`): every field's mapping is composed with the
//! transform ([`crate::field::Mapping::transformed`]), in the directory and
//! on loading, so everything downstream (binding, traversal, majorants,
//! bounds, previews' coarse levels) sees the fields where the transform
//! puts them. Fields still load lazily, and once: the wrapper owns the
//! file's reader rather than caching a second copy.
//!
//! The voxels are untouched: vector fields keep their components as
//! stored (a velocity grid's vectors are mapped by the transform where
//! they are used, [`crate::media::volume::velocity`]).

use crate::field::{Field, MatrixMapping};
use crate::io::{FieldDesc, FileError, FormatReader, VolumeFile};

struct PlacedReader {
    path: std::path::PathBuf,
    inner: Box<dyn FormatReader>,
    transform: MatrixMapping,
    descs: Vec<FieldDesc>,
}

impl FormatReader for PlacedReader {
    fn fields(&self) -> &[FieldDesc] {
        &self.descs
    }

    fn load(&self, index: usize) -> Result<Field, FileError> {
        let mut f = self.inner.load(index)?;
        // The directory's mapping was composed from the same mapping; a
        // reader whose field disagrees with its directory keeps its own.
        f.mapping = f
            .mapping
            .transformed(&self.transform, f.extents())
            .map_err(|e| FileError::new(&self.path, Some(&self.descs[index].full_name()), e.0))?;
        Ok(f)
    }

    fn bytes_read(&self) -> Option<u64> {
        self.inner.bytes_read()
    }
}

/// `file` with every field placed by `transform` (time-sampled
/// object-to-world matrices, column-vector convention). Fails, naming the
/// field, when a composed mapping is invalid (e.g. singular in between).
/// Fields already loaded through `file` are dropped (the wrapper reloads
/// them placed).
pub fn placed_file(file: VolumeFile, transform: MatrixMapping) -> Result<VolumeFile, FileError> {
    let VolumeFile { path, format, reader, .. } = file;
    let mut descs = Vec::with_capacity(reader.fields().len());
    for d in reader.fields() {
        let mut d = d.clone();
        d.mapping = d
            .mapping
            .transformed(&transform, d.extents)
            .map_err(|e| FileError::new(&path, Some(&d.full_name()), e.0))?;
        descs.push(d);
    }
    let placed = PlacedReader { path: path.clone(), inner: reader, transform, descs };
    Ok(VolumeFile::from_reader(&path, format, Box::new(placed)))
}
