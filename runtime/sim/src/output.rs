//! A frame of the simulation as renderer fields: sparse half-precision
//! fields of 8^3 blocks (an OpenVDB leaf each) over the whole domain, with a
//! matrix mapping that puts the voxels in metres.
//!
//! - `density`, `temperature`, `fuel`, `flame`: values below a cutoff
//!   ([`CUTOFF`] by default) are written as 0, and a block is stored only when one of its voxels is
//!   non-zero, so empty air costs nothing in the file.
//! - `vel` (3 components, m/s): at half the resolution (each voxel the mean
//!   of 2^3 cells' face-averaged velocities; its own mapping over the same
//!   world box), stored in the blocks that touch a scalar's block, grown by
//!   one, so a renderer blurring by it finds the velocity wherever there is
//!   something to move, and a little beyond.
//!
//! Every field's metadata names the generator, the preset, the frame, the
//! frame rate and the voxel size.

use glam::DVec3;
use nimbus_runtime::field::{
    Box3i, Field, FieldData, FieldError, Mapping, MetaValue, Metadata, Precision, SparseField,
};

use crate::Sim;
use crate::grid::Array3;

/// Scalars below this are written as 0 by default ([`frame_fields`] takes
/// another).
pub const CUTOFF: f32 = 1e-4;
/// Block order of the written fields (8^3, OpenVDB's leaf).
pub const BLOCK_ORDER: u32 = 3;

/// The names of the fields a frame holds, in file order.
pub const FIELDS: [&str; 5] = ["density", "temperature", "fuel", "flame", "vel"];

fn ferr(name: &str) -> impl Fn(FieldError) -> String + '_ {
    move |e| format!("field '{name}': {}", e.0)
}

/// The fields of the simulation's current state, as frame `frame`, with
/// scalars below `cutoff` written as 0 (a larger cutoff drops faint wisps
/// and makes smaller files).
pub fn frame_fields(sim: &Sim, frame: i64, cutoff: f32) -> Result<Vec<Field>, String> {
    let n = sim.n;
    let res = n.map(|v| v as u32);
    let window = Box3i::from_res(res);
    let min = DVec3::from_array(sim.origin.map(f64::from));
    let size = DVec3::new(n[0] as f64, n[1] as f64, n[2] as f64) * f64::from(sim.h);
    let mapping = Mapping::world_box(min, min + size).map_err(|e| e.0)?;
    let mut meta = Metadata::new();
    meta.insert("generator".into(), MetaValue::Str("nimbus sim".into()));
    meta.insert("preset".into(), MetaValue::Str(sim.preset.name.into()));
    meta.insert("frame".into(), MetaValue::Int(frame as i32));
    meta.insert("fps".into(), MetaValue::Float(sim.preset.fps));
    meta.insert("voxel_size".into(), MetaValue::Float(sim.h));
    let bs = 1usize << BLOCK_ORDER;
    let br = n.map(|v| v.div_ceil(bs));
    let nblocks = br[0] * br[1] * br[2];
    let scalars: [(&str, &Array3); 4] = [
        ("density", &sim.density),
        ("temperature", &sim.temperature),
        ("fuel", &sim.fuel),
        ("flame", &sim.flame),
    ];
    let mut occupied = vec![false; nblocks];
    let mut fields = Vec::new();
    let mut block = vec![0.0f32; bs * bs * bs];
    for (name, arr) in scalars {
        let mut s = SparseField::new(window, window, 1, Precision::F16, BLOCK_ORDER).map_err(ferr(name))?;
        for bk in 0..br[2] {
            for bj in 0..br[1] {
                for bi in 0..br[0] {
                    let mut any = false;
                    for (m, slot) in block.iter_mut().enumerate() {
                        let (i, j, k) = (bi * bs + (m & 7), bj * bs + ((m >> 3) & 7), bk * bs + (m >> 6));
                        let v = arr.at(i, j, k);
                        *slot = if v >= cutoff { v } else { 0.0 };
                        any |= *slot > 0.0;
                    }
                    if any {
                        s.set_block([bi as u32, bj as u32, bk as u32], &block).map_err(ferr(name))?;
                        occupied[(bk * br[1] + bj) * br[0] + bi] = true;
                    }
                }
            }
        }
        fields
            .push(Field::new(name, name, mapping.clone(), FieldData::Sparse(s)).with_metadata(meta.clone()));
    }
    // Velocity at half resolution (each voxel the mean of 2^3 cells, as
    // production caches often store it: blur needs the flow, not its finest
    // detail), in the half-resolution blocks that touch an occupied block,
    // grown by one.
    let hn = n.map(|v| v / 2);
    let hwindow = Box3i::from_res(hn.map(|v| v as u32));
    let hbr = hn.map(|v| v.div_ceil(bs));
    let mut vs = SparseField::new(hwindow, hwindow, 3, Precision::F16, BLOCK_ORDER).map_err(ferr("vel"))?;
    let mut vblock = vec![0.0f32; 3 * bs * bs * bs];
    for bk in 0..hbr[2] {
        for bj in 0..hbr[1] {
            for bi in 0..hbr[0] {
                // Full-resolution blocks 2b - 1 ..= 2b + 2 per axis.
                let span = |b: usize, max: usize| (2 * b).saturating_sub(1)..(2 * b + 3).min(max);
                let near = span(bk, br[2]).any(|k| {
                    span(bj, br[1]).any(|j| span(bi, br[0]).any(|i| occupied[(k * br[1] + j) * br[0] + i]))
                });
                if !near {
                    continue;
                }
                for m in 0..bs * bs * bs {
                    let (i, j, k) = (bi * bs + (m & 7), bj * bs + ((m >> 3) & 7), bk * bs + (m >> 6));
                    let mut v = [0.0f32; 3];
                    if i < hn[0] && j < hn[1] && k < hn[2] {
                        for d in 0..8 {
                            let c =
                                sim.vel.at_cell(2 * i + (d & 1), 2 * j + ((d >> 1) & 1), 2 * k + (d >> 2));
                            for a in 0..3 {
                                v[a] += 0.125 * c[a];
                            }
                        }
                    }
                    vblock[3 * m..3 * m + 3].copy_from_slice(&v);
                }
                vs.set_block([bi as u32, bj as u32, bk as u32], &vblock).map_err(ferr("vel"))?;
            }
        }
    }
    fields.push(Field::new("vel", "vel", mapping, FieldData::Sparse(vs)).with_metadata(meta));
    Ok(fields)
}
