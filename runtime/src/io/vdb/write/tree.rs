//! The tree of a written grid: leaves from a field's voxels, then OpenVDB's
//! `writeTopology` and `writeBuffers` byte streams.
//!
//! Invariants of what is written:
//! - A leaf is written only when one of its voxels differs (bitwise, after
//!   rounding to the stored precision) from the background. Its value mask
//!   is exactly those voxels; every inactive value equals the background,
//!   so every node's compression metadata byte is 0
//!   (`NO_MASK_OR_INACTIVE_VALS`) under active-mask compression, or 6
//!   (`NO_MASK_AND_ALL_VALS`, all values stored) without it.
//! - Voxels outside the field's data window are inactive background.
//! - No tiles: internal nodes have empty value masks and background tile
//!   values (zero in child slots, as OpenVDB's `writeTopology` fills them).
//! - Leaves are ordered by (root key, `Node5` slot, `Node4` slot): the
//!   depth-first order of OpenVDB's sorted root map and its child masks, in
//!   which both the topology and the buffers are visited.

use super::{GridPlan, put_values};
use crate::field::{FieldData, SparseField, SparseStore};

/// Leaf, `Node4` and `Node5` extents (log2 voxels per side).
const LEAF_LOG2: u32 = 3;
const N4_LOG2: u32 = 7;
const N5_LOG2: u32 = 12;
const LEAF_VOXELS: usize = 512;

/// Counts OpenVDB adds as grid statistics.
pub(super) struct Stats {
    pub active_voxels: u64,
    /// Inclusive index bounds of the active voxels.
    pub bounds: Option<([i32; 3], [i32; 3])>,
    pub mem_bytes: u64,
}

/// A grid's encoded topology and buffers.
pub(super) struct Encoded {
    pub topology: Vec<u8>,
    pub buffers: Vec<u8>,
    pub stats: Stats,
}

/// The empty value every block of `s` shares (rounded to the stored
/// precision), if they all share one.
pub(super) fn common_empty_value(s: &SparseField, p: &GridPlan) -> Option<Vec<f64>> {
    let nc = s.components();
    let empty: Vec<f64> = match s.store() {
        SparseStore::F16(b) => b.empty_values().iter().map(|v| v.to_f64()).collect(),
        SparseStore::F32(b) => b.empty_values().iter().map(|v| f64::from(*v)).collect(),
        SparseStore::F64(b) => b.empty_values().to_vec(),
    };
    let first: Vec<f64> = empty.get(..nc)?.iter().map(|&v| p.round(v)).collect();
    let same = empty
        .chunks_exact(nc)
        .all(|e| e.iter().zip(&first).all(|(&v, f)| p.round(v).to_bits() == f.to_bits()));
    same.then_some(first)
}

/// The sort key putting leaf origins in file order.
fn order_key(o: [i32; 3]) -> [i32; 9] {
    [
        o[0] >> N5_LOG2,
        o[1] >> N5_LOG2,
        o[2] >> N5_LOG2,
        o[0] >> N4_LOG2,
        o[1] >> N4_LOG2,
        o[2] >> N4_LOG2,
        o[0] >> LEAF_LOG2,
        o[1] >> LEAF_LOG2,
        o[2] >> LEAF_LOG2,
    ]
}

/// Origins of the leaves covering voxels `lo..=hi` (inclusive).
fn leaves_over(lo: [i32; 3], hi: [i32; 3], out: &mut Vec<[i32; 3]>) {
    let m = !((1i32 << LEAF_LOG2) - 1);
    let step = 1usize << LEAF_LOG2;
    for x in ((lo[0] & m)..=hi[0]).step_by(step) {
        for y in ((lo[1] & m)..=hi[1]).step_by(step) {
            for z in ((lo[2] & m)..=hi[2]).step_by(step) {
                out.push([x, y, z]);
            }
        }
    }
}

/// The leaves that may hold a non-background voxel, in file order.
fn candidate_leaves(p: &GridPlan) -> Vec<[i32; 3]> {
    let dw = p.field.data_window();
    let mut out = Vec::new();
    match p.field.data() {
        FieldData::Sparse(s) => {
            // Only allocated blocks and blocks whose empty value is not the
            // background can hold other values.
            let bs = s.block_size() as i64;
            let res = s.block_res();
            let nc = s.components();
            let empty_differs = |idx: usize| -> bool {
                let e = |c: usize| match s.store() {
                    SparseStore::F16(b) => b.empty_values()[idx * nc + c].to_f64(),
                    SparseStore::F32(b) => f64::from(b.empty_values()[idx * nc + c]),
                    SparseStore::F64(b) => b.empty_values()[idx * nc + c],
                };
                (0..nc).any(|c| !p.is_background(p.round(e(c)), c))
            };
            for bk in 0..res[2] {
                for bj in 0..res[1] {
                    for bi in 0..res[0] {
                        let Some(idx) = s.block_index([bi, bj, bk]) else { continue };
                        if !s.is_allocated(idx) && !empty_differs(idx) {
                            continue;
                        }
                        let b = [bi, bj, bk];
                        // Inside the data window, whose size fits an i32.
                        let lo = [0, 1, 2].map(|a| (i64::from(dw.min[a]) + i64::from(b[a]) * bs) as i32);
                        let hi = [0, 1, 2].map(|a| {
                            (i64::from(dw.min[a]) + (i64::from(b[a]) + 1) * bs - 1).min(i64::from(dw.max[a]))
                                as i32
                        });
                        leaves_over(lo, hi, &mut out);
                    }
                }
            }
        }
        _ => leaves_over(dw.min, dw.max, &mut out),
    }
    out.sort_by_key(|&o| order_key(o));
    out.dedup();
    out
}

/// Fills `vals` (512 voxels, x slowest, z fastest, components interleaved)
/// and `mask` for the leaf at `origin`; returns the active voxel count.
fn gather(p: &GridPlan, origin: [i32; 3], vals: &mut [f64], mask: &mut [u64; 8]) -> usize {
    let dw = p.field.data_window();
    let nc = p.nc;
    *mask = [0; 8];
    let mut active = 0;
    for slot in 0..LEAF_VOXELS {
        let s = slot as i32;
        let ijk = [origin[0] + (s >> 6), origin[1] + ((s >> 3) & 7), origin[2] + (s & 7)];
        let v = &mut vals[slot * nc..slot * nc + nc];
        let mut on = false;
        if dw.contains(ijk) {
            for (c, x) in v.iter_mut().enumerate() {
                *x = p.round(p.field.voxel_f64(ijk, c));
                on |= !p.is_background(*x, c);
            }
        }
        if on {
            mask[slot / 64] |= 1 << (slot % 64);
            active += 1;
        } else {
            v.copy_from_slice(&p.background);
        }
    }
    active
}

/// `writeCompressedValues` for a node whose inactive values all equal the
/// background: the metadata byte, then the values (only the active ones
/// under active-mask compression, else all), zip-wrapped when asked.
fn put_node_values(
    out: &mut Vec<u8>,
    p: &GridPlan,
    all: &[f64],
    active: Option<&[f64]>,
) -> Result<(), String> {
    let masked = p.compression & super::COMPRESS_ACTIVE_MASK != 0;
    // 0 = NO_MASK_OR_INACTIVE_VALS, 6 = NO_MASK_AND_ALL_VALS.
    out.push(if masked { 0 } else { 6 });
    let vals = if masked { active.unwrap_or(&[]) } else { all };
    // OpenVDB's HalfWriter writes nothing at all for an empty half array.
    if p.half && vals.is_empty() {
        return Ok(());
    }
    let mut raw = Vec::new();
    put_values(&mut raw, vals, p.stored());
    if p.compression & super::COMPRESS_ZIP == 0 {
        out.extend_from_slice(&raw);
        return Ok(());
    }
    // zipToStream: the compressed size and bytes, or the negated raw size and
    // the raw bytes when compression does not shrink them.
    // miniz_oxide itself (not flate2, whose backend depends on the features
    // other crates turn on), so the same fields always give the same bytes.
    let zipped = miniz_oxide::deflate::compress_to_vec_zlib(&raw, 6);
    if zipped.len() < raw.len() {
        super::put_i64(out, zipped.len() as i64);
        out.extend_from_slice(&zipped);
    } else {
        super::put_i64(out, -(raw.len() as i64));
        out.extend_from_slice(&raw);
    }
    Ok(())
}

fn put_mask(out: &mut Vec<u8>, words: &[u64]) {
    for w in words {
        out.extend_from_slice(&w.to_le_bytes());
    }
}

/// Slot of `o` in the internal node with `log2` children per side whose
/// children span `child_log2`.
fn slot(o: [i32; 3], log2: u32, child_log2: u32) -> usize {
    let m = (1i32 << log2) - 1;
    let l = |a: i32| ((a >> child_log2) & m) as usize;
    (l(o[0]) << (2 * log2)) | (l(o[1]) << log2) | l(o[2])
}

/// Topology of one internal node: child mask, (empty) value mask, values.
fn put_internal(out: &mut Vec<u8>, p: &GridPlan, log2: u32, child_slots: &[usize]) -> Result<(), String> {
    let slots = 1usize << (3 * log2);
    let mut child_mask = vec![0u64; slots / 64];
    for &s in child_slots {
        child_mask[s / 64] |= 1 << (s % 64);
    }
    put_mask(out, &child_mask);
    put_mask(out, &vec![0u64; slots / 64]);
    let masked = p.compression & super::COMPRESS_ACTIVE_MASK != 0;
    let all = if masked {
        Vec::new()
    } else {
        let mut v = Vec::with_capacity(slots * p.nc);
        for s in 0..slots {
            if child_mask[s / 64] >> (s % 64) & 1 != 0 {
                v.extend(std::iter::repeat_n(0.0, p.nc));
            } else {
                v.extend_from_slice(&p.background);
            }
        }
        v
    };
    put_node_values(out, p, &all, None)
}

/// Builds the grid's topology and buffers from its field.
pub(super) fn build(p: &GridPlan) -> Result<Encoded, String> {
    let nc = p.nc;
    let mut vals = vec![0.0f64; LEAF_VOXELS * nc];
    let mut active_vals = Vec::with_capacity(LEAF_VOXELS * nc);
    let mut leaves: Vec<([i32; 3], [u64; 8])> = Vec::new();
    let mut buffers = Vec::new();
    let mut active_voxels = 0u64;
    let (mut lo, mut hi) = ([i32::MAX; 3], [i32::MIN; 3]);
    for origin in candidate_leaves(p) {
        let mut mask = [0u64; 8];
        let n = gather(p, origin, &mut vals, &mut mask);
        if n == 0 {
            continue;
        }
        active_voxels += n as u64;
        active_vals.clear();
        for slot in 0..LEAF_VOXELS {
            if mask[slot / 64] >> (slot % 64) & 1 != 0 {
                active_vals.extend_from_slice(&vals[slot * nc..slot * nc + nc]);
                let s = slot as i32;
                let ijk = [origin[0] + (s >> 6), origin[1] + ((s >> 3) & 7), origin[2] + (s & 7)];
                for a in 0..3 {
                    lo[a] = lo[a].min(ijk[a]);
                    hi[a] = hi[a].max(ijk[a]);
                }
            }
        }
        // LeafNode::writeBuffers: the value mask again, then the values.
        put_mask(&mut buffers, &mask);
        put_node_values(&mut buffers, p, &vals, Some(&active_vals))?;
        leaves.push((origin, mask));
    }

    // Tree::writeTopology: buffer count, background, root tile and child
    // counts, then each root child depth-first.
    let mut topo = Vec::new();
    topo.extend_from_slice(&1i32.to_le_bytes());
    put_values(&mut topo, &p.background, p.full);
    let root_key = |o: [i32; 3]| o.map(|v| v & !((1 << N5_LOG2) - 1));
    let n4_key = |o: [i32; 3]| o.map(|v| v & !((1 << N4_LOG2) - 1));
    let roots: Vec<&[([i32; 3], [u64; 8])]> =
        leaves.chunk_by(|a, b| root_key(a.0) == root_key(b.0)).collect();
    super::put_u32(&mut topo, 0); // no root tiles
    super::put_u32(&mut topo, roots.len() as u32);
    let (mut n5_count, mut n4_count) = (0u64, 0u64);
    for group in &roots {
        let key = root_key(group[0].0);
        for v in key {
            topo.extend_from_slice(&v.to_le_bytes());
        }
        let n4s: Vec<&[([i32; 3], [u64; 8])]> = group.chunk_by(|a, b| n4_key(a.0) == n4_key(b.0)).collect();
        let n5_slots: Vec<usize> = n4s.iter().map(|g| slot(g[0].0, 5, N4_LOG2)).collect();
        put_internal(&mut topo, p, 5, &n5_slots)?;
        n5_count += 1;
        for g in &n4s {
            let leaf_slots: Vec<usize> = g.iter().map(|l| slot(l.0, 4, LEAF_LOG2)).collect();
            put_internal(&mut topo, p, 4, &leaf_slots)?;
            n4_count += 1;
            for (_, mask) in g.iter() {
                put_mask(&mut topo, mask);
            }
        }
    }
    let bounds = (active_voxels > 0).then_some((lo, hi));
    // OpenVDB's memUsage, roughly: node tables of value-or-pointer unions and
    // masks, leaf values and masks.
    let value = (p.full.bytes() * nc) as u64;
    let union = value.max(8);
    let mem_bytes = n5_count * (32768 * union + 2 * 4096 + 16)
        + n4_count * (4096 * union + 2 * 512 + 16)
        + leaves.len() as u64 * (512 * value + 64 + 32)
        + 64;
    Ok(Encoded { topology: topo, buffers, stats: Stats { active_voxels, bounds, mem_bytes } })
}
