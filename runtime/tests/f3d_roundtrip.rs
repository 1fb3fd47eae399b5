//! Every storage x precision x components x mapping combination written as
//! .f3d and read back bit-exactly; plus many fields in one file.

use crate::field_common;

use field_common::*;
use nimbus_runtime::field::Field;
use nimbus_runtime::io::{self, f3d};

#[test]
fn every_combination_round_trips_bit_exactly() {
    let dir = std::env::temp_dir().join(format!("nimbus_f3d_rt_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut n = 0;
    for (label, data) in all_data() {
        for (mname, mapping) in mappings() {
            let f = Field::new("smoke", "density", mapping, data.clone()).with_metadata(metadata());
            let path = dir.join(format!("{label}_{mname}.f3d"));
            f3d::write(&path, &[&f]).unwrap();
            let file = io::open(&path).unwrap();
            assert_eq!(file.fields().len(), 1);
            let d = &file.fields()[0];
            assert_eq!(d.kind, f.kind(), "{label} {mname}");
            assert_eq!(d.precision, f.precision(), "{label} {mname}");
            assert_eq!(d.active_voxels, f.active_voxels(), "{label} {mname}");
            let g = file.load("density").unwrap();
            assert_bit_equal(&f, &g, &format!("{label} {mname}"));
            n += 1;
        }
    }
    assert_eq!(n, 15 * 5);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn many_fields_share_partitions_by_name_and_mapping() {
    let maps = mappings();
    let mut fields = Vec::new();
    for (i, (label, data)) in all_data().into_iter().enumerate() {
        // Two field names, mappings cycling: several partitions per name,
        // several layers per partition.
        let name = if i % 2 == 0 { "fire" } else { "smoke" };
        let mapping = maps[i % 3].1.clone();
        fields.push(Field::new(name, label, mapping, data));
    }
    let refs: Vec<&Field> = fields.iter().collect();
    let bytes = f3d::encode(&refs).unwrap();
    let path = std::env::temp_dir().join(format!("nimbus_f3d_multi_{}.f3d", std::process::id()));
    std::fs::write(&path, bytes).unwrap();
    let file = io::open(&path).unwrap();
    assert_eq!(file.fields().len(), fields.len());
    for f in &fields {
        let g = file.load(&format!("{}:{}", f.name, f.attribute)).unwrap();
        assert_bit_equal(f, &g, &format!("{}:{}", f.name, f.attribute));
    }
    std::fs::remove_file(&path).ok();
}

#[test]
fn legacy_single_matrix_form_is_read() {
    // The reference files hold only the old "MatrixFieldMapping data".
    let file = io::open(reference("field3d/dense_half.f3d")).unwrap();
    assert_eq!(file.fields()[0].mapping.time_samples(), 1);
}

#[test]
fn mappings_are_written_in_field3d_1_7_form() {
    // Field3D reads "MatrixFieldMapping data" before the time samples, so a
    // moving mapping must not carry it; matrices are [4, 4] doubles, times
    // floats, z_distribution an int.
    let maps = mappings();
    let a = Field::new("a", "d", maps[2].1.clone(), dense(nimbus_runtime::field::Precision::F32, 1, 1));
    let b = Field::new("b", "d", maps[4].1.clone(), dense(nimbus_runtime::field::Precision::F32, 1, 2));
    let h = hdf5_reader::Hdf5File::from_bytes(&f3d::encode(&[&a, &b]).unwrap()).unwrap();
    let m = h.group("/a.0/mapping").unwrap();
    assert!(m.attribute("MatrixFieldMapping data").is_err());
    assert_eq!(m.attribute("num_time_samples").unwrap().read_1d::<i32>().unwrap(), vec![3]);
    assert_eq!(m.attribute("matrix_2").unwrap().shape, vec![4, 4]);
    assert!(matches!(
        m.attribute("time_1").unwrap().datatype,
        hdf5_reader::Datatype::FloatingPoint { size: 4, .. }
    ));
    let f = h.group("/b.0/mapping").unwrap();
    assert_eq!(f.attribute("mapping_type").unwrap().read_string().unwrap(), "FrustumFieldMapping");
    assert_eq!(f.attribute("z_distribution").unwrap().read_1d::<i32>().unwrap(), vec![1]);
    assert_eq!(f.attribute("screen_to_world_0").unwrap().shape, vec![4, 4]);
}

#[test]
fn times_a_float_cannot_hold_are_refused() {
    use nimbus_runtime::field::{Mapping, MatrixMapping};
    let m = glam::DMat4::IDENTITY;
    let mapping = Mapping::Matrix(MatrixMapping::new(vec![(0.0, m), (0.1, m)]).unwrap());
    let f = Field::new("a", "d", mapping, dense(nimbus_runtime::field::Precision::F32, 1, 1));
    let e = f3d::encode(&[&f]).unwrap_err().to_string();
    assert!(e.contains("time sample 0.1"), "{e}");
}
