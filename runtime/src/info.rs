//! What `nimbus info` reports about a volume file: one [`FieldInfo`] per
//! field, built from the file's directory alone (no voxels are read), plus
//! the memory of fields that happen to be loaded already.
//!
//! World bounds are the axis-aligned box of the data window's corners,
//! unioned over the mapping's time samples (so a moving field's box covers
//! its whole motion).

use serde::Serialize;

use crate::field::mapping::to_imath;
use crate::field::{Box3i, FieldKind, Mapping, Metadata, Precision};
use crate::io::{FieldDesc, VolumeFile};

/// A mapping as reported.
#[derive(Debug, Clone, Serialize)]
pub struct MappingInfo {
    /// Field3D class name (`MatrixFieldMapping`, `FrustumFieldMapping`,
    /// `NullFieldMapping`).
    #[serde(rename = "type")]
    pub kind: String,
    pub time_samples: Vec<f64>,
    /// Frustum mappings: `perspective` or `uniform`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub z_distribution: Option<String>,
    /// Matrix mappings: the first sample's local-to-world, Imath order.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub local_to_world: Option<[f64; 16]>,
}

/// One field's description.
#[derive(Debug, Clone, Serialize)]
pub struct FieldInfo {
    pub name: String,
    pub attribute: String,
    pub kind: FieldKind,
    pub components: usize,
    pub precision: Precision,
    pub bit_depth: u32,
    /// Voxels per axis of the data window.
    pub resolution: [u64; 3],
    pub extents: Box3i,
    pub data_window: Box3i,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub block_order: Option<u32>,
    pub active_voxels: u64,
    pub world_bounds_min: [f64; 3],
    pub world_bounds_max: [f64; 3],
    pub mapping: MappingInfo,
    /// Bytes in memory, when the field is loaded.
    pub memory_bytes: Option<u64>,
    pub metadata: Metadata,
}

fn mapping_info(m: &Mapping) -> MappingInfo {
    match m {
        Mapping::Null => MappingInfo {
            kind: m.class_name().into(),
            time_samples: vec![0.0],
            z_distribution: None,
            local_to_world: None,
        },
        Mapping::Matrix(mm) => MappingInfo {
            kind: m.class_name().into(),
            time_samples: mm.samples().iter().map(|s| s.0).collect(),
            z_distribution: None,
            local_to_world: Some(to_imath(&mm.samples()[0].1)),
        },
        Mapping::Frustum(fm) => MappingInfo {
            kind: m.class_name().into(),
            time_samples: fm.samples().iter().map(|s| s.0).collect(),
            z_distribution: Some(fm.z_distribution().name().into()),
            local_to_world: None,
        },
    }
}

/// World bounds of a described field, unioned over its time samples.
pub fn world_bounds(d: &FieldDesc) -> ([f64; 3], [f64; 3]) {
    let info = mapping_info(&d.mapping);
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for t in info.time_samples {
        let (a, b) = d.mapping.at(t, d.extents).voxel_box_world_bounds(d.data_window);
        for i in 0..3 {
            lo[i] = lo[i].min(a[i]);
            hi[i] = hi[i].max(b[i]);
        }
    }
    (lo, hi)
}

/// Describes every field of `file` from its directory.
pub fn describe(file: &VolumeFile) -> Vec<FieldInfo> {
    file.fields()
        .iter()
        .enumerate()
        .map(|(i, d)| {
            let (lo, hi) = world_bounds(d);
            FieldInfo {
                name: d.name.clone(),
                attribute: d.attribute.clone(),
                kind: d.kind,
                components: d.components,
                precision: d.precision,
                bit_depth: d.precision.bits(),
                resolution: d.data_window.size().unwrap_or_default(),
                extents: d.extents,
                data_window: d.data_window,
                block_order: d.block_order,
                active_voxels: d.active_voxels,
                world_bounds_min: lo,
                world_bounds_max: hi,
                mapping: mapping_info(&d.mapping),
                memory_bytes: file.loaded(i).map(|f| f.memory_bytes() as u64),
                metadata: d.metadata.clone(),
            }
        })
        .collect()
}
