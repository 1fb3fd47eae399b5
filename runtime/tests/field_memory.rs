//! Memory and lazy loading: sparse fields cost their payload (within 10%)
//! per active voxel; opening a multi-field file reads no voxel data and
//! loading one field leaves the others unread.

use crate::field_common;

use field_common::*;
use nimbus_runtime::field::{Box3i, DenseField, Field, FieldData, Mapping, Precision, SparseField};
use nimbus_runtime::io::{self, f3d};

/// A 256^3 sparse field with about a third of its 16^3 blocks allocated.
fn sparse_field(p: Precision) -> Field {
    let dw = Box3i::from_res([256, 256, 256]);
    let mut s = SparseField::new(dw, dw, 1, p, 4).unwrap();
    let mut rng = Rng(17);
    let block = vec![0.5f32; 4096];
    for idx in 0..s.block_count() {
        if rng.next_u64().is_multiple_of(3) {
            s.set_block_index(idx, &block).unwrap();
        }
    }
    Field::new("smoke", "density", Mapping::Null, FieldData::Sparse(s))
}

#[test]
fn sparse_bytes_per_active_voxel_are_within_ten_percent_of_the_payload() {
    for (p, payload) in [(Precision::F16, 2.0), (Precision::F32, 4.0)] {
        let f = sparse_field(p);
        let active = f.active_voxels();
        assert!(active > 1_000_000, "{active}");
        let per_voxel = f.memory_bytes() as f64 / active as f64;
        println!(
            "sparse {}: {} active voxels, {} bytes, {per_voxel:.4} bytes per active voxel (payload {payload})",
            p.name(),
            active,
            f.memory_bytes()
        );
        assert!(per_voxel >= payload, "{per_voxel} is below the payload: miscounted");
        assert!(per_voxel <= payload * 1.1, "{per_voxel} exceeds the payload by more than 10%");
    }
}

#[test]
fn opening_reads_no_voxels_and_loading_reads_one_field() {
    // Three 48^3 f32 dense fields (432 KiB each) and a sparse one.
    let dw = Box3i::from_res([48, 48, 48]);
    let mut fields = Vec::new();
    for (i, name) in ["density", "temperature", "fuel"].iter().enumerate() {
        let mut d = DenseField::zeros(dw, dw, 1, Precision::F32).unwrap();
        d.set_voxel([1, 2, 3], 0, i as f64 + 1.0).unwrap();
        fields.push(Field::new("fire", *name, Mapping::Null, FieldData::Dense(d)));
    }
    fields.push(Field::new("fire", "vel", Mapping::Null, sparse(Precision::F32, 3, 9)));
    let refs: Vec<&Field> = fields.iter().collect();
    let path = std::env::temp_dir().join(format!("nimbus_lazy_{}.f3d", std::process::id()));
    f3d::write(&path, &refs).unwrap();
    let file_len = std::fs::metadata(&path).unwrap().len();
    let payload = 48u64 * 48 * 48 * 4;

    let file = io::open(&path).unwrap();
    assert_eq!(file.fields().len(), 4);
    let after_open = file.bytes_read().unwrap();
    println!("file {file_len} bytes; open read {after_open} bytes");
    // The directory is a few KiB; any single voxel array is 432 KiB.
    assert!(after_open < payload / 4, "open read {after_open} bytes");
    for i in 0..4 {
        assert!(file.loaded(i).is_none());
    }

    let t = file.load("temperature").unwrap();
    assert_eq!(t.voxel_f64([1, 2, 3], 0), 2.0);
    let after_load = file.bytes_read().unwrap();
    let delta = after_load - after_open;
    println!("loading one field read {delta} bytes");
    assert!(delta >= payload, "loading read only {delta} bytes");
    assert!(delta < payload + payload / 2, "loading read {delta} bytes: more than one field");
    let ti = file.find("temperature").unwrap();
    for i in 0..4 {
        assert_eq!(file.loaded(i).is_some(), i == ti, "field {i}");
    }
    // A second load is served from the cache.
    let again = file.load("fire:temperature").unwrap();
    assert!(std::sync::Arc::ptr_eq(&t, &again));
    assert_eq!(file.bytes_read().unwrap(), after_load);
    std::fs::remove_file(&path).ok();
}
