//! OpenVDB `.vdb` reader: file format versions 222 (per-grid compression and
//! mask-compressed nodes) to 224 (the current format; OpenVDB 10 writes it).
//! The writer ([`encode`], [`write`]; `vdb/write.rs`) writes format 224 from
//! fields, and this reader reads its files back voxel for voxel.
//!
//! Written from OpenVDB's sources (`io/Archive.cc`, `io/File.cc`,
//! `io/GridDescriptor.cc`, `io/Compression.{h,cc}`, `tree/*Node.h`,
//! `math/Maps.h`); no OpenVDB code or crate is used.
//!
//! File layout (little-endian):
//! ```text
//! header   i64 magic 0x56444220 ("VDB "), u32 file version, u32 library major,
//!          u32 library minor, u8 has-grid-offsets, 36-byte UUID text,
//!          file metadata (see metadata.rs), i32 grid count
//! per grid descriptor: name, grid type (`Tree_float_5_4_3`, with the suffix
//!          `_HalfFloat` when saved as half), instance parent name (strings),
//!          i64 grid position, i64 block position, i64 end position
//!          at grid position: u32 compression flags (zip 1, active mask 2,
//!          blosc 4), grid metadata, transform, tree topology; at block
//!          position: the leaf buffers; the next descriptor follows at end position.
//! ```
//!
//! [`VdbFile::open`] reads only the directory (descriptors, metadata,
//! transform and background of every grid, skipping voxel data with the grid
//! offsets); [`VdbFile::load`] reads one grid's bytes and decodes its tree into
//! the faithful [`Tree`] form. Every size read from the file is checked against
//! the bytes present before anything is allocated; malformed input gives a
//! [`VdbError`] naming the file, the grid, the byte offset and the problem.

mod blosc;
mod compression;
mod error;
pub mod import;
mod input;
mod mask;
mod metadata;
mod transform;
mod tree;
mod write;

pub use compression::VdbValue;
pub use error::VdbError;
pub use import::{VdbReader, open};
pub use mask::Mask;
pub use metadata::{MetaValue, Metadata};
pub use transform::{Map, Mat4, Transform};
pub use tree::{Internal, Leaf, Node, Node4, Node5, RootTile, Tree};
pub use write::{WriteCodec, WriteOptions, encode, encode_with, index_to_world, write, write_with};

use compression::{COMPRESS_ACTIVE_MASK, COMPRESS_BLOSC, COMPRESS_ZIP, Codec};
use error::Problem;
use input::Input;
use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

const MAGIC: i64 = 0x5644_4220;
/// First format with per-grid compression flags and mask-compressed nodes.
pub const MIN_FILE_VERSION: u32 = 222;
/// The newest format (OpenVDB 6..12 write this).
pub const MAX_FILE_VERSION: u32 = 224;
const HALF_SUFFIX: &str = "_HalfFloat";
/// OpenVDB separates a duplicate grid name from its index with this byte.
const NAME_SEP: char = '\u{1e}';

/// Element type of a supported grid.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ValueType {
    Float,
    Double,
    Vec3s,
    Vec3d,
}

impl ValueType {
    fn from_grid_type(t: &str) -> Option<Self> {
        Some(match t {
            "Tree_float_5_4_3" => ValueType::Float,
            "Tree_double_5_4_3" => ValueType::Double,
            "Tree_vec3s_5_4_3" => ValueType::Vec3s,
            "Tree_vec3d_5_4_3" => ValueType::Vec3d,
            _ => return None,
        })
    }
    pub fn components(self) -> usize {
        match self {
            ValueType::Float | ValueType::Double => 1,
            ValueType::Vec3s | ValueType::Vec3d => 3,
        }
    }
}

/// Which codec a grid's node values use.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CodecKind {
    None,
    Zip,
    Blosc,
}

/// The background of a grid, typed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Background {
    Float(f32),
    Double(f64),
    Vec3s([f32; 3]),
    Vec3d([f64; 3]),
}

/// What the directory knows about one grid, without its voxels.
#[derive(Debug, Clone, PartialEq)]
pub struct GridInfo {
    /// Name without OpenVDB's duplicate-name suffix.
    pub name: String,
    /// Name as stored (unique within the file).
    pub unique_name: String,
    /// Grid type as stored, without `_HalfFloat`.
    pub grid_type: String,
    /// `None` for a grid type this reader does not decode.
    pub value_type: Option<ValueType>,
    pub saved_as_half: bool,
    /// Non-empty for an instance sharing another grid's tree.
    pub instance_parent: String,
    /// Raw compression flags (zip 1, active mask 2, blosc 4).
    pub compression: u32,
    pub metadata: Metadata,
    pub transform: Transform,
    /// `None` for unsupported value types.
    pub background: Option<Background>,
    pub grid_pos: u64,
    pub block_pos: u64,
    pub end_pos: u64,
}

impl GridInfo {
    pub fn codec(&self) -> CodecKind {
        if self.compression & COMPRESS_BLOSC != 0 {
            CodecKind::Blosc
        } else if self.compression & COMPRESS_ZIP != 0 {
            CodecKind::Zip
        } else {
            CodecKind::None
        }
    }
    pub fn active_mask_compression(&self) -> bool {
        self.compression & COMPRESS_ACTIVE_MASK != 0
    }
    /// `file_voxel_count` from the grid metadata (written by OpenVDB), if present.
    pub fn stored_active_voxel_count(&self) -> Option<u64> {
        match self.metadata.get("file_voxel_count") {
            Some(MetaValue::Int64(n)) => u64::try_from(*n).ok(),
            _ => None,
        }
    }
    /// `file_bbox_min`/`file_bbox_max` from the grid metadata, if present.
    pub fn stored_index_bounds(&self) -> Option<([i32; 3], [i32; 3])> {
        match (self.metadata.get("file_bbox_min"), self.metadata.get("file_bbox_max")) {
            (Some(MetaValue::Vec3i(a)), Some(MetaValue::Vec3i(b))) => Some((*a, *b)),
            _ => None,
        }
    }
}

/// A decoded tree of any supported value type.
#[derive(Debug, Clone, PartialEq)]
pub enum GridTree {
    Float(Tree<f32>),
    Double(Tree<f64>),
    Vec3s(Tree<[f32; 3]>),
    Vec3d(Tree<[f64; 3]>),
}

impl GridTree {
    pub fn active_voxel_count(&self) -> u64 {
        match self {
            GridTree::Float(t) => t.active_voxel_count(),
            GridTree::Double(t) => t.active_voxel_count(),
            GridTree::Vec3s(t) => t.active_voxel_count(),
            GridTree::Vec3d(t) => t.active_voxel_count(),
        }
    }
    pub fn active_bounds(&self) -> Option<([i32; 3], [i32; 3])> {
        match self {
            GridTree::Float(t) => t.active_bounds(),
            GridTree::Double(t) => t.active_bounds(),
            GridTree::Vec3s(t) => t.active_bounds(),
            GridTree::Vec3d(t) => t.active_bounds(),
        }
    }
    pub fn leaf_count(&self) -> usize {
        match self {
            GridTree::Float(t) => t.leaf_count(),
            GridTree::Double(t) => t.leaf_count(),
            GridTree::Vec3s(t) => t.leaf_count(),
            GridTree::Vec3d(t) => t.leaf_count(),
        }
    }
}

/// One loaded grid: its directory entry and its tree.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    pub info: GridInfo,
    pub tree: GridTree,
}

/// The file header.
#[derive(Debug, Clone, PartialEq)]
pub struct Header {
    pub file_version: u32,
    pub library_version: (u32, u32),
    pub uuid: String,
    pub metadata: Metadata,
}

enum Source {
    Path,
    Bytes(Arc<[u8]>),
}

/// An open `.vdb` file: its header and grid directory. Voxels are read only by
/// [`load`](Self::load).
pub struct VdbFile {
    path: PathBuf,
    source: Source,
    len: u64,
    /// Bytes read from the source so far (directory and grids).
    bytes_read: AtomicU64,
    pub header: Header,
    pub grids: Vec<GridInfo>,
}

impl std::fmt::Debug for VdbFile {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("VdbFile")
            .field("path", &self.path)
            .field("header", &self.header)
            .field("grids", &self.grids)
            .finish()
    }
}

impl VdbFile {
    /// Opens a file and reads its directory.
    pub fn open(path: impl AsRef<Path>) -> Result<Self, VdbError> {
        let path = path.as_ref();
        let io_err =
            |e: std::io::Error| VdbError::from_problem(path, None, Problem::new(format!("cannot read: {e}")));
        let len = std::fs::metadata(path).map_err(io_err)?.len();
        let mut f = VdbFile {
            path: path.to_path_buf(),
            source: Source::Path,
            len,
            bytes_read: AtomicU64::new(0),
            header: empty_header(),
            grids: vec![],
        };
        f.read_directory()?;
        Ok(f)
    }

    /// Reads a file held in memory; `path` only names it in errors.
    pub fn from_bytes(path: impl Into<PathBuf>, bytes: impl Into<Arc<[u8]>>) -> Result<Self, VdbError> {
        let bytes: Arc<[u8]> = bytes.into();
        let len = bytes.len() as u64;
        let mut f = VdbFile {
            path: path.into(),
            source: Source::Bytes(bytes),
            len,
            bytes_read: AtomicU64::new(0),
            header: empty_header(),
            grids: vec![],
        };
        f.read_directory()?;
        Ok(f)
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Bytes read from the file so far (to check that opening is lazy).
    pub fn bytes_read(&self) -> u64 {
        self.bytes_read.load(Ordering::Relaxed)
    }

    /// The file's size in bytes.
    pub fn len(&self) -> u64 {
        self.len
    }

    /// True for an empty file (which never opens, as it has no header).
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The directory entry of a grid, by name or unique name.
    pub fn grid(&self, name: &str) -> Option<&GridInfo> {
        self.grids
            .iter()
            .find(|g| g.unique_name == name)
            .or_else(|| self.grids.iter().find(|g| g.name == name))
    }

    /// Reads bytes `start..start+len` of the file (the caller has checked the range).
    fn read_range(&self, start: u64, len: u64) -> Result<Vec<u8>, Problem> {
        self.bytes_read.fetch_add(len, Ordering::Relaxed);
        match &self.source {
            Source::Bytes(b) => Ok(b[start as usize..(start + len) as usize].to_vec()),
            Source::Path => {
                let mut file =
                    File::open(&self.path).map_err(|e| Problem::new(format!("cannot open: {e}")))?;
                file.seek(SeekFrom::Start(start))
                    .map_err(|e| Problem::at(start, format!("cannot seek: {e}")))?;
                let mut v = vec![0u8; len as usize];
                file.read_exact(&mut v)
                    .map_err(|e| Problem::at(start, format!("cannot read {len} bytes: {e}")))?;
                Ok(v)
            }
        }
    }

    /// Runs `parse` over bytes from `start`, reading more (up to `limit`) while
    /// it runs out; this keeps directory reads small for large files.
    fn parse_at<R>(
        &self,
        start: u64,
        limit: u64,
        parse: impl Fn(&mut Input) -> Result<R, Problem>,
    ) -> Result<R, Problem> {
        let mut n = 4096u64;
        loop {
            let take = n.min(limit.saturating_sub(start));
            let bytes = self.read_range(start, take)?;
            match parse(&mut Input::new(&bytes, start)) {
                Err(p) if p.truncated && start + take < limit => n *= 4,
                r => return r,
            }
        }
    }

    fn read_directory(&mut self) -> Result<(), VdbError> {
        let err = |grid: Option<&str>, p| VdbError::from_problem(&self.path, grid, p);
        let (header, mut pos, count) = self.parse_at(0, self.len, read_header).map_err(|p| err(None, p))?;
        let mut grids: Vec<GridInfo> = Vec::new();
        for gi in 0..count {
            let desc = self.parse_at(pos, self.len, read_descriptor).map_err(|p| {
                err(None, Problem { message: format!("grid descriptor {gi}: {}", p.message), ..p })
            })?;
            let Descriptor { name, grid_type, parent, grid_pos: gp, block_pos: bp, end_pos: ep, after } =
                desc;
            let gerr = |p| VdbError::from_problem(&self.path, Some(&name), p);
            // An instance stores no tree, and OpenVDB writes its block position as 0.
            let instance = !parent.is_empty();
            let bp = if instance && bp == 0 { ep } else { bp };
            if !(after <= gp && gp <= bp && bp <= ep && ep <= self.len) {
                return Err(gerr(Problem::at(
                    after - 24,
                    format!(
                        "grid offsets {gp}, {bp}, {ep} are not ordered within the file of {} bytes",
                        self.len
                    ),
                )));
            }
            let (half, base_type) = match grid_type.strip_suffix(HALF_SUFFIX) {
                Some(t) => (true, t.to_owned()),
                None => (false, grid_type.clone()),
            };
            let value_type = ValueType::from_grid_type(&base_type);
            let head = self
                .parse_at(gp, bp, |inp| read_grid_head(inp, if instance { None } else { value_type }))
                .map_err(gerr)?;
            if grids.iter().any(|g| g.unique_name == name) {
                return Err(gerr(Problem::new("two grids have this name")));
            }
            grids.push(GridInfo {
                name: name.split(NAME_SEP).next().unwrap_or_default().to_owned(),
                unique_name: name.clone(),
                grid_type: base_type,
                value_type,
                saved_as_half: half,
                instance_parent: parent,
                compression: head.compression,
                metadata: head.metadata,
                transform: head.transform,
                background: head.background,
                grid_pos: gp,
                block_pos: bp,
                end_pos: ep,
            });
            pos = ep;
        }
        // Instances take their background from their parent.
        for i in 0..grids.len() {
            if !grids[i].instance_parent.is_empty() {
                let parent = grids.iter().find(|g| g.unique_name == grids[i].instance_parent);
                grids[i].background = parent.and_then(|p| p.background);
            }
        }
        self.header = header;
        self.grids = grids;
        Ok(())
    }

    /// Reads one grid's tree (by name or unique name).
    pub fn load(&self, name: &str) -> Result<Grid, VdbError> {
        let info = self.grid(name).ok_or_else(|| {
            let names: Vec<&str> = self.grids.iter().map(|g| g.unique_name.as_str()).collect();
            VdbError::from_problem(
                &self.path,
                Some(name),
                Problem::new(format!("no such grid; the file has {names:?}")),
            )
        })?;
        // An instance shares its parent's tree; follow the chain (bounded by the grid count).
        let mut src = info;
        for _ in 0..=self.grids.len() {
            if src.instance_parent.is_empty() {
                let tree = self
                    .load_tree(src)
                    .map_err(|p| VdbError::from_problem(&self.path, Some(&src.unique_name), p))?;
                return Ok(Grid { info: info.clone(), tree });
            }
            src = self.grid(&src.instance_parent).ok_or_else(|| {
                VdbError::from_problem(
                    &self.path,
                    Some(&info.unique_name),
                    Problem::new(format!("instance parent '{}' is not in the file", src.instance_parent)),
                )
            })?;
        }
        Err(VdbError::from_problem(
            &self.path,
            Some(&info.unique_name),
            Problem::new("grid instances form a cycle"),
        ))
    }

    fn load_tree(&self, info: &GridInfo) -> Result<GridTree, Problem> {
        let Some(vt) = info.value_type else {
            return Err(Problem::new(format!(
                "grid type '{}' is not supported (float, double, vec3s, vec3d)",
                info.grid_type
            )));
        };
        let bytes = self.read_range(info.grid_pos, info.end_pos - info.grid_pos)?;
        let mut inp = Input::new(&bytes, info.grid_pos);
        read_grid_head(&mut inp, Some(vt))?;
        let half = info.saved_as_half;
        let c = info.compression;
        Ok(match vt {
            ValueType::Float => GridTree::Float(read_tree(&mut inp, info, c, half)?),
            ValueType::Double => GridTree::Double(read_tree(&mut inp, info, c, half)?),
            ValueType::Vec3s => GridTree::Vec3s(read_tree(&mut inp, info, c, half)?),
            ValueType::Vec3d => GridTree::Vec3d(read_tree(&mut inp, info, c, half)?),
        })
    }
}

fn empty_header() -> Header {
    Header { file_version: 0, library_version: (0, 0), uuid: String::new(), metadata: Metadata::default() }
}

/// Reads the topology (positioned after the background) and the buffers.
fn read_tree<T: VdbValue>(
    inp: &mut Input,
    info: &GridInfo,
    compression: u32,
    half: bool,
) -> Result<Tree<T>, Problem> {
    let background = Tree::<T>::read_background(inp)?;
    let codec = Codec { compression, half, background };
    let mut tree = Tree::read_topology(inp, &codec)?;
    if inp.offset() != info.block_pos {
        return Err(Problem::at(
            inp.offset(),
            format!(
                "topology ends at byte {} but the grid's buffers start at {}",
                inp.offset(),
                info.block_pos
            ),
        ));
    }
    tree.read_buffers(inp, &codec)?;
    if inp.offset() != info.end_pos {
        return Err(Problem::at(
            inp.offset(),
            format!("leaf buffers end at byte {} but the grid ends at {}", inp.offset(), info.end_pos),
        ));
    }
    Ok(tree)
}

fn read_header(inp: &mut Input) -> Result<(Header, u64, usize), Problem> {
    let magic = inp.i64("magic number")?;
    if magic != MAGIC {
        return Err(Problem::at(
            0,
            format!("not an OpenVDB file (magic number {magic:#x}, expected 0x56444220)"),
        ));
    }
    let at = inp.offset();
    let file_version = inp.u32("file format version")?;
    if !(MIN_FILE_VERSION..=MAX_FILE_VERSION).contains(&file_version) {
        return Err(Problem::at(
            at,
            format!(
                "file format version {file_version} is not supported ({MIN_FILE_VERSION}..={MAX_FILE_VERSION})"
            ),
        ));
    }
    let library_version = (inp.u32("library major version")?, inp.u32("library minor version")?);
    let at = inp.offset();
    if inp.u8("has-grid-offsets flag")? == 0 {
        return Err(Problem::at(
            at,
            "file has no grid offsets (written as a stream); cannot read grids selectively",
        ));
    }
    let uuid = String::from_utf8_lossy(inp.bytes(36, "file UUID")?).into_owned();
    let metadata = metadata::read_meta(inp)?;
    let at = inp.offset();
    let count = inp.i32("grid count")?;
    // A descriptor takes at least 3 length words and 3 offsets.
    let count = usize::try_from(count)
        .ok()
        .filter(|&c| c <= inp.remaining() / 36 || c == 0)
        .ok_or_else(|| Problem::at(at, format!("grid count {count} is impossible")))?;
    Ok((Header { file_version, library_version, uuid, metadata }, inp.offset(), count))
}

/// A grid's entry in the file's directory (OpenVDB `GridDescriptor`).
struct Descriptor {
    /// The grid's unique name (with OpenVDB's `NAME_SEP` suffix for repeated names).
    name: String,
    /// The grid type string, e.g. `Tree_float_5_4_3` (with `_HalfFloat` when saved as half).
    grid_type: String,
    /// The grid this one instances; empty for a grid with its own tree.
    parent: String,
    /// Where the grid's head, its tree's buffers and its end are in the file.
    grid_pos: u64,
    block_pos: u64,
    end_pos: u64,
    /// Where the descriptor itself ends.
    after: u64,
}

fn read_descriptor(inp: &mut Input) -> Result<Descriptor, Problem> {
    let name = inp.string("grid name")?;
    let grid_type = inp.string("grid type")?;
    let parent = inp.string("instance parent name")?;
    let mut offs = [0u64; 3];
    for o in &mut offs {
        let at = inp.offset();
        let v = inp.i64("grid offset")?;
        *o = u64::try_from(v).map_err(|_| Problem::at(at, format!("negative grid offset {v}")))?;
    }
    let [grid_pos, block_pos, end_pos] = offs;
    Ok(Descriptor { name, grid_type, parent, grid_pos, block_pos, end_pos, after: inp.offset() })
}

struct GridHead {
    compression: u32,
    metadata: Metadata,
    transform: Transform,
    background: Option<Background>,
}

fn read_grid_head(inp: &mut Input, vt: Option<ValueType>) -> Result<GridHead, Problem> {
    let at = inp.offset();
    let compression = inp.u32("grid compression flags")?;
    if compression & !(COMPRESS_ZIP | COMPRESS_ACTIVE_MASK | COMPRESS_BLOSC) != 0 {
        return Err(Problem::at(at, format!("unknown compression flags {compression:#x}")));
    }
    if compression & COMPRESS_ZIP != 0 && compression & COMPRESS_BLOSC != 0 {
        return Err(Problem::at(at, "compression flags ask for both zip and blosc"));
    }
    let metadata = metadata::read_meta(inp)?;
    let transform = transform::read_transform(inp)?;
    // Peek at the background (for the directory); the tree reader reads it again.
    let save = inp.offset();
    let background = match vt {
        None => None,
        Some(ValueType::Float) => Some(Background::Float(Tree::<f32>::read_background(inp)?)),
        Some(ValueType::Double) => Some(Background::Double(Tree::<f64>::read_background(inp)?)),
        Some(ValueType::Vec3s) => Some(Background::Vec3s(Tree::<[f32; 3]>::read_background(inp)?)),
        Some(ValueType::Vec3d) => Some(Background::Vec3d(Tree::<[f64; 3]>::read_background(inp)?)),
    };
    inp.seek(save)?;
    Ok(GridHead { compression, metadata, transform, background })
}
