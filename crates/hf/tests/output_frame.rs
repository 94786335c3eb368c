//! The frame model's own checks: row counts, shapes, names, duplicates.

use hf::output::{Array, Dtype, Frame, Group, OutputError, Topology};

#[test]
fn inconsistent_row_counts_name_group_and_field() {
    let mut g = Group::new("grains", Topology::points("xy")).unwrap();
    g.insert(
        "xy",
        Array::from_rows(&[[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]]),
    )
    .unwrap();
    let e = g
        .insert("radius", Array::from_vec(vec![1e-3, 2e-3]))
        .unwrap_err();
    assert!(
        matches!(&e, OutputError::InconsistentRows { group, field, rows: 2, expected: 3 } if group == "grains" && field == "radius"),
        "{e}"
    );
    assert_eq!(
        e.to_string(),
        "group \"grains\": field \"radius\" has 2 rows, the group has 3"
    );
    // The failed insert left the group unchanged.
    assert_eq!((g.rows(), g.fields().count()), (3, 1));
}

#[test]
fn shapes_and_types() {
    let a = Array::from_rows(&[[1u32, 2, 3], [4, 5, 6]]);
    assert_eq!(
        (a.rows(), a.cols(), a.shape(), a.dtype()),
        (2, Some(3), vec![2, 3], Dtype::U32)
    );
    assert_eq!(a.values::<u32>(), Some(&[1, 2, 3, 4, 5, 6][..]));
    assert_eq!(a.values::<f64>(), None);
    let e = Array::from_flat(vec![1.0; 5], 2).unwrap_err();
    assert!(
        matches!(
            e,
            OutputError::BadShape {
                len: 5,
                cols: 2,
                ..
            }
        ),
        "{e}"
    );
    assert!(Array::from_flat(Vec::<u8>::new(), 0).is_err());
    let empty = Array::from_flat(Vec::<i64>::new(), 3).unwrap();
    assert_eq!(empty.shape(), vec![0, 3]);
}

#[test]
fn names_are_checked() {
    for bad in ["", "a/b", ".hidden", "sp ace", "é", &"x".repeat(65)] {
        let e = Group::new(bad, Topology::None).unwrap_err();
        assert!(
            matches!(e, OutputError::InvalidName { what: "group", .. }),
            "{bad:?}: {e}"
        );
    }
    let mut g = Group::new("vps", Topology::None).unwrap();
    assert!(matches!(
        g.insert("P<1>", Array::from_vec(vec![1.0])),
        Err(OutputError::InvalidName { what: "field", .. })
    ));
    g.insert("liquid_fraction", Array::from_vec(vec![1.0]))
        .unwrap();
    let e = g
        .insert("liquid_fraction", Array::from_vec(vec![0.5]))
        .unwrap_err();
    assert!(e.to_string().contains("vps/liquid_fraction"), "{e}");
    let mut f = Frame::new(0.0, 0);
    f.add_group(g.clone()).unwrap();
    assert!(matches!(
        f.add_group(g),
        Err(OutputError::Duplicate { what: "group", .. })
    ));
}
