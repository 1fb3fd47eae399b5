//! Volume files: one lazily-loaded interface over Field3D (`.f3d`), raw
//! (`.raw` + `.json` sidecar) and OpenVDB (`.vdb`) files.
//!
//! [`VolumeFile::open`] reads only a file's *directory*: each field's name,
//! attribute, layout, precision, components, extents, data window, mapping,
//! active voxel count and metadata ([`FieldDesc`]). No voxel payload is read
//! until [`VolumeFile::load`] asks for one field; loaded fields are cached
//! (shared as `Arc<Field>`), so a field is read at most once and the others
//! stay on disk.
//!
//! # Adding a format
//!
//! A format implements [`FormatReader`] (directory + load by index) and is
//! dispatched on the file extension in [`VolumeFile::open`]. The OpenVDB
//! reader (`vdb` module) implements `pub fn open(path: &Path) ->
//! Result<Box<dyn FormatReader>, FileError>` and is hooked in the `"vdb"` arm.
//!
//! # Errors
//!
//! Every failure is a [`FileError`] naming the file, the field when there is
//! one, and what is wrong. Readers validate every size read from a file
//! against [`crate::field::MAX_VOXELS`] / [`crate::field::MAX_FIELD_BYTES`]
//! (and against the data actually present) before allocating.

pub mod coarse;
pub mod f3d;
pub mod placed;
pub mod raw;
pub mod vdb;

use std::fmt;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use crate::field::{Box3i, Field, FieldKind, Mapping, Metadata, Precision};

/// An error reading or writing a volume file.
#[derive(Debug, Clone, PartialEq)]
pub struct FileError {
    pub path: PathBuf,
    /// The field concerned, as `name:attribute` or a layer path.
    pub field: Option<String>,
    pub message: String,
}

impl FileError {
    pub fn new(path: &Path, field: Option<&str>, message: impl Into<String>) -> FileError {
        FileError { path: path.to_path_buf(), field: field.map(str::to_string), message: message.into() }
    }
}

impl fmt::Display for FileError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.field {
            Some(field) => write!(f, "{}: field '{}': {}", self.path.display(), field, self.message),
            None => write!(f, "{}: {}", self.path.display(), self.message),
        }
    }
}

impl std::error::Error for FileError {}

/// The file formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Field3d,
    Raw,
    Vdb,
}

impl Format {
    pub fn name(self) -> &'static str {
        match self {
            Format::Field3d => "Field3D",
            Format::Raw => "raw",
            Format::Vdb => "OpenVDB",
        }
    }
}

/// What a file's directory says about one field, known without its voxels.
#[derive(Debug, Clone)]
pub struct FieldDesc {
    /// Field name (Field3D partition, VDB grid name, raw file stem).
    pub name: String,
    /// Attribute (Field3D layer, e.g. "density"; VDB and raw: the grid name).
    pub attribute: String,
    pub kind: FieldKind,
    pub components: usize,
    pub precision: Precision,
    pub extents: Box3i,
    pub data_window: Box3i,
    pub mapping: Mapping,
    /// Voxels with stored values (see [`Field::active_voxels`]).
    pub active_voxels: u64,
    /// Sparse block order, for sparse fields.
    pub block_order: Option<u32>,
    pub metadata: Metadata,
}

impl FieldDesc {
    /// `name:attribute`, the unambiguous way to ask for the field.
    pub fn full_name(&self) -> String {
        format!("{}:{}", self.name, self.attribute)
    }
}

/// A format's reader: its directory, and its fields' voxels on demand.
pub trait FormatReader: Send + Sync {
    /// The directory, in file order.
    fn fields(&self) -> &[FieldDesc];
    /// Reads field `index`'s voxels (index into [`FormatReader::fields`]).
    fn load(&self, index: usize) -> Result<Field, FileError>;
    /// Bytes read from the file so far (for measuring lazy loading); readers
    /// that cannot count return `None`.
    fn bytes_read(&self) -> Option<u64> {
        None
    }
}

/// An open volume file.
pub struct VolumeFile {
    path: PathBuf,
    format: Format,
    reader: Box<dyn FormatReader>,
    cache: Mutex<Vec<Option<Arc<Field>>>>,
}

impl fmt::Debug for VolumeFile {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("VolumeFile")
            .field("path", &self.path)
            .field("format", &self.format)
            .field("fields", &self.fields().len())
            .finish()
    }
}

/// Opens a volume file, reading only its directory. The format comes from
/// the extension: `.f3d`, `.raw` (with its `.json` sidecar; the `.json` may
/// also be given), `.vdb`.
pub fn open(path: impl AsRef<Path>) -> Result<VolumeFile, FileError> {
    VolumeFile::open(path)
}

impl VolumeFile {
    pub fn open(path: impl AsRef<Path>) -> Result<VolumeFile, FileError> {
        let path = path.as_ref();
        let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).unwrap_or_default();
        let (format, reader): (Format, Box<dyn FormatReader>) = match ext.as_str() {
            "f3d" => (Format::Field3d, Box::new(f3d::F3dReader::open(path)?)),
            "raw" | "json" => (Format::Raw, Box::new(raw::RawReader::open(path)?)),
            "vdb" => (Format::Vdb, vdb::open(path)?),
            _ => {
                return Err(FileError::new(
                    path,
                    None,
                    format!("unknown volume file extension '.{ext}' (expected .f3d, .vdb or .raw)"),
                ));
            }
        };
        Ok(Self::from_reader(path, format, reader))
    }

    /// Wraps a format reader (used by format modules and tests).
    pub fn from_reader(path: &Path, format: Format, reader: Box<dyn FormatReader>) -> VolumeFile {
        let n = reader.fields().len();
        VolumeFile { path: path.to_path_buf(), format, reader, cache: Mutex::new(vec![None; n]) }
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    pub fn format(&self) -> Format {
        self.format
    }

    /// The directory.
    pub fn fields(&self) -> &[FieldDesc] {
        self.reader.fields()
    }

    /// Finds a field by `name:attribute` (or `name.attribute`), or by its
    /// attribute or name alone when that is unambiguous.
    pub fn find(&self, query: &str) -> Result<usize, FileError> {
        let fields = self.fields();
        let exact: Vec<usize> = (0..fields.len())
            .filter(|&i| {
                let f = &fields[i];
                query == f.full_name() || query == format!("{}.{}", f.name, f.attribute)
            })
            .collect();
        if let [i] = exact[..] {
            return Ok(i);
        }
        for pick in [|f: &FieldDesc, q: &str| f.attribute == q, |f: &FieldDesc, q: &str| f.name == q] {
            let hits: Vec<usize> = (0..fields.len()).filter(|&i| pick(&fields[i], query)).collect();
            match hits.len() {
                0 => continue,
                1 => return Ok(hits[0]),
                _ => {
                    let names: Vec<String> = hits.iter().map(|&i| fields[i].full_name()).collect();
                    return Err(FileError::new(
                        &self.path,
                        Some(query),
                        format!("ambiguous field name; candidates: {}", names.join(", ")),
                    ));
                }
            }
        }
        let names: Vec<String> = fields.iter().map(FieldDesc::full_name).collect();
        Err(FileError::new(
            &self.path,
            Some(query),
            format!("no such field; the file holds: {}", names.join(", ")),
        ))
    }

    /// Loads (or returns the cached) field named `query` (see
    /// [`VolumeFile::find`]).
    pub fn load(&self, query: &str) -> Result<Arc<Field>, FileError> {
        let i = self.find(query)?;
        self.load_index(i)
    }

    /// Loads (or returns the cached) field `index`.
    pub fn load_index(&self, index: usize) -> Result<Arc<Field>, FileError> {
        if index >= self.fields().len() {
            return Err(FileError::new(&self.path, None, format!("field index {index} out of range")));
        }
        if let Some(f) = self.loaded(index) {
            return Ok(f);
        }
        // Read outside the lock so other fields can load concurrently; two
        // threads racing on one field both read it and one result is kept.
        let field = Arc::new(self.reader.load(index)?);
        let mut cache = self.cache.lock().unwrap_or_else(|e| e.into_inner());
        Ok(cache[index].get_or_insert(field).clone())
    }

    /// The field at `index` if it has been loaded.
    pub fn loaded(&self, index: usize) -> Option<Arc<Field>> {
        let cache = self.cache.lock().unwrap_or_else(|e| e.into_inner());
        cache.get(index).and_then(|f| f.clone())
    }

    /// Bytes read from the file so far, if the reader counts them.
    pub fn bytes_read(&self) -> Option<u64> {
        self.reader.bytes_read()
    }
}
