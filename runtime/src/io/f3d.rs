//! Field3D `.f3d` files (in progress).

use std::path::Path;

use super::{FieldDesc, FileError, FormatReader};
use crate::field::Field;

/// An open Field3D file.
pub struct F3dReader {
    fields: Vec<FieldDesc>,
}

impl F3dReader {
    pub fn open(path: &Path) -> Result<F3dReader, FileError> {
        Err(FileError::new(path, None, "Field3D reading is not implemented yet"))
    }
}

impl FormatReader for F3dReader {
    fn fields(&self) -> &[FieldDesc] {
        &self.fields
    }
    fn load(&self, _index: usize) -> Result<Field, FileError> {
        Err(FileError::new(Path::new(""), None, "not implemented"))
    }
}
