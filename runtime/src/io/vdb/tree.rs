//! The faithful in-memory form of an OpenVDB `Tree_*_5_4_3` and its reader
//! (`tree/RootNode.h`, `InternalNode.h`, `LeafNode.h`: `readTopology`, then
//! `readBuffers`).
//!
//! Layout: a root map from 4096^3-aligned origins to tiles or 32^3 internal
//! nodes (`Node5`), whose slots hold tiles (128^3 voxels) or 16^3 internal
//! nodes (`Node4`), whose slots hold tiles (8^3 voxels) or 8^3 leaves. Slot `n`
//! of a node with `2^L` children per side is local coordinate
//! `(n >> 2L, (n >> L) & (2^L-1), n & (2^L-1))` (z fastest), as in OpenVDB.
//!
//! File order: `readTopology` is depth-first: root background, tile and child
//! counts, the tiles, then each child (its child mask, value mask, compressed
//! tile values, then its children recursively; a leaf's topology is only its
//! value mask). `readBuffers` then visits the leaves in the same depth-first
//! order (root children in sorted coordinate order, as OpenVDB's `std::map`),
//! each holding its value mask again and its compressed values.
//!
//! Invariants after reading: origins are aligned to their node size, root
//! entries are sorted by origin with no duplicates, `children[k]` sits at slot
//! `child_slots[k]` (increasing), and every node's value array is complete.
//! Memory is bounded by a fixed multiple of the file's size, since every node
//! needs its masks in the file.

use super::compression::{Codec, VdbValue, read_values};
use super::error::Problem;
use super::input::Input;
use super::mask::Mask;

/// Behaviour shared by leaves and internal nodes.
pub trait Node<T: VdbValue>: Sized {
    /// log2 of the node's extent in voxels per side.
    const TOTAL: u32;
    /// Fewest bytes a node's topology takes in a file (used to bound counts).
    const MIN_BYTES: usize;
    #[doc(hidden)]
    fn read_topology(inp: &mut Input, origin: [i32; 3], codec: &Codec<T>) -> Result<Self, Problem>;
    #[doc(hidden)]
    fn read_buffers(&mut self, inp: &mut Input, codec: &Codec<T>) -> Result<(), Problem>;
    /// Value and active state at a coordinate inside the node.
    fn get(&self, ijk: [i32; 3]) -> (T, bool);
    fn origin(&self) -> [i32; 3];
    /// Calls `f` for every leaf, in file order.
    fn for_each_leaf<'a>(&'a self, f: &mut dyn FnMut(&'a Leaf<T>));
    /// Calls `f(origin, log2 size, value, active)` for every tile below this node.
    fn for_each_tile(&self, f: &mut dyn FnMut([i32; 3], u32, T, bool));
}

/// An 8^3 leaf: value mask and 512 values (x slowest, z fastest).
#[derive(Debug, Clone, PartialEq)]
pub struct Leaf<T> {
    pub origin: [i32; 3],
    pub value_mask: Mask,
    pub values: Vec<T>,
}

impl<T> Leaf<T> {
    pub const LOG2: u32 = 3;
    /// Slot of a coordinate inside the leaf.
    pub fn slot(ijk: [i32; 3]) -> usize {
        (((ijk[0] & 7) << 6) | ((ijk[1] & 7) << 3) | (ijk[2] & 7)) as usize
    }
    /// Coordinate of a slot.
    pub fn coord(&self, slot: usize) -> [i32; 3] {
        let s = slot as i32;
        [self.origin[0] + (s >> 6), self.origin[1] + ((s >> 3) & 7), self.origin[2] + (s & 7)]
    }
}

impl<T: VdbValue> Node<T> for Leaf<T> {
    const TOTAL: u32 = 3;
    const MIN_BYTES: usize = 64;
    fn read_topology(inp: &mut Input, origin: [i32; 3], _: &Codec<T>) -> Result<Self, Problem> {
        let value_mask = Mask::read(inp, 512, "leaf value mask")?;
        Ok(Leaf { origin, value_mask, values: Vec::new() })
    }
    fn read_buffers(&mut self, inp: &mut Input, codec: &Codec<T>) -> Result<(), Problem> {
        // The buffer repeats the value mask; OpenVDB skips it on seekable
        // streams and uses the topology's mask, and so do we.
        inp.bytes(64, "leaf value mask")?;
        let mut values = vec![T::default(); 512];
        read_values(inp, &mut values, &self.value_mask, codec)?;
        self.values = values;
        Ok(())
    }
    fn get(&self, ijk: [i32; 3]) -> (T, bool) {
        let s = Self::slot(ijk);
        (self.values[s], self.value_mask.is_on(s))
    }
    fn origin(&self) -> [i32; 3] {
        self.origin
    }
    fn for_each_leaf<'a>(&'a self, f: &mut dyn FnMut(&'a Leaf<T>)) {
        f(self)
    }
    fn for_each_tile(&self, _: &mut dyn FnMut([i32; 3], u32, T, bool)) {}
}

/// An internal node with `2^LOG2` slots per side, each a tile or a child `C`.
#[derive(Debug, Clone, PartialEq)]
pub struct Internal<T, C, const LOG2: u32> {
    pub origin: [i32; 3],
    pub child_mask: Mask,
    pub value_mask: Mask,
    /// Tile values for every slot (child slots hold the default value).
    pub values: Vec<T>,
    /// Children in increasing slot order; `child_slots[k]` is the slot of `children[k]`.
    pub children: Vec<C>,
    pub child_slots: Vec<u32>,
}

/// The 16^3 internal node (children are leaves).
pub type Node4<T> = Internal<T, Leaf<T>, 4>;
/// The 32^3 internal node (children are `Node4`).
pub type Node5<T> = Internal<T, Node4<T>, 5>;

impl<T: VdbValue, C: Node<T>, const LOG2: u32> Internal<T, C, LOG2> {
    const SLOTS: usize = 1 << (3 * LOG2);
    fn slot(ijk: [i32; 3]) -> usize {
        let m = (1i32 << LOG2) - 1;
        let l = |a: i32| ((a >> C::TOTAL) & m) as usize;
        (l(ijk[0]) << (2 * LOG2)) | (l(ijk[1]) << LOG2) | l(ijk[2])
    }
    /// Origin of slot `n`.
    pub fn slot_origin(&self, n: usize) -> [i32; 3] {
        let m = (1usize << LOG2) - 1;
        let local = [n >> (2 * LOG2), (n >> LOG2) & m, n & m];
        [0, 1, 2].map(|a| self.origin[a] + ((local[a] as i32) << C::TOTAL))
    }
}

impl<T: VdbValue, C: Node<T>, const LOG2: u32> Node<T> for Internal<T, C, LOG2> {
    const TOTAL: u32 = LOG2 + C::TOTAL;
    const MIN_BYTES: usize = 2 * Self::SLOTS / 8 + 1;
    fn read_topology(inp: &mut Input, origin: [i32; 3], codec: &Codec<T>) -> Result<Self, Problem> {
        let child_mask = Mask::read(inp, Self::SLOTS, "internal node child mask")?;
        let value_mask = Mask::read(inp, Self::SLOTS, "internal node value mask")?;
        let mut values = vec![T::default(); Self::SLOTS];
        read_values(inp, &mut values, &value_mask, codec)?;
        let mut node = Internal {
            origin,
            child_mask,
            value_mask,
            values,
            children: Vec::new(),
            child_slots: Vec::new(),
        };
        let slots: Vec<usize> = node.child_mask.iter_on().collect();
        if slots.len() > inp.remaining() / C::MIN_BYTES {
            return Err(Problem::at(
                inp.offset(),
                format!("{} children cannot fit in the bytes left", slots.len()),
            ));
        }
        node.children.reserve(slots.len());
        for &n in &slots {
            node.values[n] = T::default();
            let child = C::read_topology(inp, node.slot_origin(n), codec)?;
            node.children.push(child);
            node.child_slots.push(n as u32);
        }
        Ok(node)
    }
    fn read_buffers(&mut self, inp: &mut Input, codec: &Codec<T>) -> Result<(), Problem> {
        for c in &mut self.children {
            c.read_buffers(inp, codec)?;
        }
        Ok(())
    }
    fn get(&self, ijk: [i32; 3]) -> (T, bool) {
        let s = Self::slot(ijk);
        if self.child_mask.is_on(s) {
            match self.child_slots.binary_search(&(s as u32)) {
                Ok(k) => self.children[k].get(ijk),
                Err(_) => (self.values[s], false),
            }
        } else {
            (self.values[s], self.value_mask.is_on(s))
        }
    }
    fn origin(&self) -> [i32; 3] {
        self.origin
    }
    fn for_each_leaf<'a>(&'a self, f: &mut dyn FnMut(&'a Leaf<T>)) {
        for c in &self.children {
            c.for_each_leaf(f);
        }
    }
    fn for_each_tile(&self, f: &mut dyn FnMut([i32; 3], u32, T, bool)) {
        for n in 0..Self::SLOTS {
            if !self.child_mask.is_on(n) {
                f(self.slot_origin(n), C::TOTAL, self.values[n], self.value_mask.is_on(n));
            }
        }
        for c in &self.children {
            c.for_each_tile(f);
        }
    }
}

/// A root tile: a 4096^3 region of one value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RootTile<T> {
    pub origin: [i32; 3],
    pub value: T,
    pub active: bool,
}

/// A whole tree: background, root tiles and root children, sorted by origin.
#[derive(Debug, Clone, PartialEq)]
pub struct Tree<T> {
    pub background: T,
    pub tiles: Vec<RootTile<T>>,
    pub children: Vec<Node5<T>>,
}

/// log2 of the extent of a root entry (32 * 16 * 8 = 4096).
pub const ROOT_CHILD_LOG2: u32 = 12;

fn aligned(o: [i32; 3], log2: u32) -> bool {
    o.iter().all(|&v| v & ((1 << log2) - 1) == 0)
}

impl<T: VdbValue> Tree<T> {
    /// Reads the background (needed by the value decoder) without the rest.
    pub(crate) fn read_background(inp: &mut Input) -> Result<T, Problem> {
        inp.i32("tree buffer count")?;
        Ok(T::from_le(inp.bytes(T::SIZE, "background value")?))
    }

    /// `Tree::readTopology` after the background (see [`read_background`](Self::read_background)).
    pub(crate) fn read_topology(inp: &mut Input, codec: &Codec<T>) -> Result<Self, Problem> {
        let at = inp.offset();
        let ntiles = inp.u32("root tile count")? as usize;
        let nchildren = inp.u32("root child count")? as usize;
        if ntiles > inp.remaining() / (13 + T::SIZE) {
            return Err(Problem::at(
                at,
                format!("root tile count {ntiles} is impossible for the bytes left"),
            ));
        }
        let mut tiles = Vec::with_capacity(ntiles);
        for _ in 0..ntiles {
            let tat = inp.offset();
            let origin = inp.coord("root tile origin")?;
            let value = T::from_le(inp.bytes(T::SIZE, "root tile value")?);
            let active = inp.u8("root tile active flag")? != 0;
            if !aligned(origin, ROOT_CHILD_LOG2) {
                return Err(Problem::at(
                    tat,
                    format!("root tile origin {origin:?} is not a multiple of 4096"),
                ));
            }
            tiles.push(RootTile { origin, value, active });
        }
        // A child needs 12 bytes of origin and two 4096-byte masks.
        if nchildren > inp.remaining() / (12 + 8192) {
            return Err(Problem::at(
                at + 4,
                format!("root child count {nchildren} is impossible for the bytes left"),
            ));
        }
        let mut children = Vec::with_capacity(nchildren);
        for _ in 0..nchildren {
            let cat = inp.offset();
            let origin = inp.coord("root child origin")?;
            if !aligned(origin, ROOT_CHILD_LOG2) {
                return Err(Problem::at(
                    cat,
                    format!("root child origin {origin:?} is not a multiple of 4096"),
                ));
            }
            children.push(Node5::read_topology(inp, origin, codec)?);
        }
        tiles.sort_by_key(|t| t.origin);
        // Buffers follow in std::map order (sorted), whatever order topology used.
        children.sort_by_key(|c| c.origin);
        let mut keys: Vec<[i32; 3]> =
            tiles.iter().map(|t| t.origin).chain(children.iter().map(|c| c.origin)).collect();
        keys.sort();
        if let Some(w) = keys.windows(2).find(|w| w[0] == w[1]) {
            return Err(Problem::at(at, format!("root has two entries at {:?}", w[0])));
        }
        Ok(Tree { background: codec.background, tiles, children })
    }

    pub(crate) fn read_buffers(&mut self, inp: &mut Input, codec: &Codec<T>) -> Result<(), Problem> {
        for c in &mut self.children {
            c.read_buffers(inp, codec)?;
        }
        Ok(())
    }

    /// Value and active state at an index coordinate (OpenVDB `probeValue`).
    pub fn get(&self, ijk: [i32; 3]) -> (T, bool) {
        let key = ijk.map(|v| v & !((1 << ROOT_CHILD_LOG2) - 1));
        if let Ok(k) = self.children.binary_search_by_key(&key, |c| c.origin) {
            return self.children[k].get(ijk);
        }
        if let Ok(k) = self.tiles.binary_search_by_key(&key, |t| t.origin) {
            return (self.tiles[k].value, self.tiles[k].active);
        }
        (self.background, false)
    }

    pub fn for_each_leaf<'a>(&'a self, f: &mut dyn FnMut(&'a Leaf<T>)) {
        for c in &self.children {
            c.for_each_leaf(f);
        }
    }

    /// Calls `f(origin, log2 size, value, active)` for every tile at every
    /// level (root tiles have log2 size 12, `Node5` tiles 7, `Node4` tiles 3).
    pub fn for_each_tile(&self, f: &mut dyn FnMut([i32; 3], u32, T, bool)) {
        for t in &self.tiles {
            f(t.origin, ROOT_CHILD_LOG2, t.value, t.active);
        }
        for c in &self.children {
            c.for_each_tile(f);
        }
    }

    pub fn leaf_count(&self) -> usize {
        let mut n = 0;
        self.for_each_leaf(&mut |_| n += 1);
        n
    }

    /// Active voxels, counting active tiles by their volume (OpenVDB `activeVoxelCount`).
    pub fn active_voxel_count(&self) -> u64 {
        let mut n = 0u64;
        self.for_each_leaf(&mut |l| n += l.value_mask.count_on() as u64);
        self.for_each_tile(&mut |_, log2, _, active| {
            if active {
                n += 1u64 << (3 * log2);
            }
        });
        n
    }

    /// Inclusive index bounds of the active voxels and tiles, or `None`.
    pub fn active_bounds(&self) -> Option<([i32; 3], [i32; 3])> {
        let mut lo = [i32::MAX; 3];
        let mut hi = [i32::MIN; 3];
        let mut add = |a: [i32; 3], b: [i32; 3]| {
            for i in 0..3 {
                lo[i] = lo[i].min(a[i]);
                hi[i] = hi[i].max(b[i]);
            }
        };
        self.for_each_leaf(&mut |l| {
            for s in l.value_mask.iter_on() {
                let c = l.coord(s);
                add(c, c);
            }
        });
        self.for_each_tile(&mut |o, log2, _, active| {
            if active {
                add(o, o.map(|v| v.saturating_add((1 << log2) - 1)));
            }
        });
        (lo[0] <= hi[0]).then_some((lo, hi))
    }
}
