//! The XDMF file beside out.h5: parsed back as XML, every HDF5 path it references must exist
//! with the stated dimensions and number type, topologies must match the groups' row counts,
//! and the temporal collections must list every frame's time in order.

use std::collections::BTreeMap;
use std::path::Path;

use hf::output::{xdmf_path_for, Array, Frame, Group, H5Writer, RunMeta, Topology};

fn frame(k: usize) -> Frame {
    let n = 5 + 3 * k;
    let xy: Vec<[f64; 2]> = (0..n)
        .map(|i| [i as f64 * 1e-3, (i * i % 7) as f64 * 1e-3])
        .collect();
    let grains = Group::new("grains", Topology::points("xy"))
        .unwrap()
        .with("xy", Array::from_rows(&xy))
        .unwrap()
        .with("radius", Array::from_vec(vec![5e-4; n]))
        .unwrap()
        .with("force", Array::from_rows(&vec![[1.0, -2.0]; n]))
        .unwrap()
        .with("bonded", Array::from_vec(vec![1u8; n]))
        .unwrap();
    let pairs: Vec<[u32; 2]> = (0..n - 1).map(|i| [i as u32, i as u32 + 1]).collect();
    let bonds = Group::new("bonds", Topology::lines("grains", "xy", "pairs"))
        .unwrap()
        .with("pairs", Array::from_rows(&pairs))
        .unwrap()
        .with("broken", Array::from_vec(vec![0u8; n - 1]))
        .unwrap();
    let tri: Vec<[i64; 3]> = (0..n - 2)
        .map(|i| [i as i64, i as i64 + 1, i as i64 + 2])
        .collect();
    let vps = Group::new("vps", Topology::triangles("grains", "xy", "triangles"))
        .unwrap()
        .with("triangles", Array::from_rows(&tri))
        .unwrap()
        .with("P", Array::from_vec(vec![1.5e7; n - 2]))
        .unwrap()
        .with("densities", Array::from_rows(&vec![[977.0, 1.2]; n - 2]))
        .unwrap()
        .with(
            "cell_flags",
            Array::from_flat(vec![0u32; 3 * (n - 2)], 3).unwrap(),
        )
        .unwrap();
    let mut f = Frame::new(k as f64 * 2.5e-4, k as u64 * 25)
        .with(grains)
        .unwrap()
        .with(bonds)
        .unwrap();
    // VPs exist only from frame 1 on (before the first mesh there are none) and frame 2 has an
    // empty solid-cell group, which must be left out of the XDMF.
    if k >= 1 {
        f.add_group(vps).unwrap();
    }
    // Solid cells are triangles of the pore mesh, whose vertices (a group that is not drawn
    // itself) differ from the grain centres, as in the model (spec §2).
    let mesh = Group::new("mesh_vertices", Topology::None)
        .unwrap()
        .with("xy", Array::from_rows(&vec![[0.5e-3, 0.5e-3]; 2 * n + 1]))
        .unwrap();
    f.add_group(mesh).unwrap();
    let cells = Group::new(
        "solid_cells",
        Topology::triangles("mesh_vertices", "xy", "tri"),
    )
    .unwrap()
    .with(
        "tri",
        Array::from_flat(if k == 2 { vec![] } else { vec![0u32, 1, 2] }, 3).unwrap(),
    )
    .unwrap()
    .with(
        "T",
        Array::from_vec(if k == 2 { vec![] } else { vec![343.15] }),
    )
    .unwrap();
    f.add_group(cells).unwrap();
    f
}

/// Checks one DataItem against the HDF5 file it names (existence, dimensions, number type)
/// and returns its dimensions.
fn check_data_item(dir: &Path, item: roxmltree::Node) -> Vec<usize> {
    assert_eq!(item.attribute("Format"), Some("HDF"));
    let text = item.text().unwrap().trim();
    let (file, path) = text.split_once(':').unwrap();
    // File names are relative to the .xmf's directory: run.frames/NNNNNN.h5.
    assert!(
        file.starts_with("run.frames/") && file.ends_with(".h5"),
        "{file}"
    );
    let h5 = hdf5::File::open(dir.join(file)).unwrap_or_else(|e| panic!("{file}: {e}"));
    let ds = h5
        .dataset(path)
        .unwrap_or_else(|e| panic!("{file}:{path} referenced by the XDMF: {e}"));
    let dims: Vec<usize> = item
        .attribute("Dimensions")
        .unwrap()
        .split(' ')
        .map(|d| d.parse().unwrap())
        .collect();
    assert_eq!(ds.shape(), dims, "{path}");
    let desc = ds.dtype().unwrap().to_descriptor().unwrap().to_string();
    let nt = (
        item.attribute("NumberType").unwrap(),
        item.attribute("Precision").unwrap(),
    );
    let expected = match desc.as_str() {
        "float64" => ("Float", "8"),
        "int64" => ("Int", "8"),
        "uint32" => ("UInt", "4"),
        "uint8" => ("UChar", "1"),
        other => panic!("{path}: unexpected type {other}"),
    };
    assert_eq!(nt, expected, "{path}");
    dims
}

#[test]
fn xdmf_references_existing_datasets_with_their_shapes() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.h5");
    let mut w = H5Writer::create(&path, &RunMeta::default()).unwrap();
    let frames: Vec<Frame> = (0..4).map(frame).collect();
    for f in &frames {
        w.write_frame(f).unwrap();
        // Rewritten atomically after every frame: no temporary file remains.
        assert!(!dir.path().join("run.xmf.tmp").exists());
    }
    drop(w);
    let xmf = xdmf_path_for(&path);
    assert_eq!(xmf, dir.path().join("run.xmf"));
    let text = std::fs::read_to_string(&xmf).unwrap();
    // The file starts with the customary `<!DOCTYPE Xdmf SYSTEM "Xdmf.dtd" []>`.
    let opts = roxmltree::ParsingOptions {
        allow_dtd: true,
        ..Default::default()
    };
    let doc = roxmltree::Document::parse_with_options(&text, opts).unwrap();

    let root = doc.root_element();
    assert_eq!(root.tag_name().name(), "Xdmf");
    let domain = root.children().find(|n| n.has_tag_name("Domain")).unwrap();
    let collections: Vec<_> = domain
        .children()
        .filter(|n| n.has_tag_name("Grid"))
        .collect();
    let mut times_by_group: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    let mut n_items = 0;
    for c in &collections {
        assert_eq!(c.attribute("GridType"), Some("Collection"));
        assert_eq!(c.attribute("CollectionType"), Some("Temporal"));
        let gname = c.attribute("Name").unwrap().to_string();
        for g in c.children().filter(|n| n.has_tag_name("Grid")) {
            assert_eq!(g.attribute("GridType"), Some("Uniform"));
            let t: f64 = g
                .children()
                .find(|n| n.has_tag_name("Time"))
                .unwrap()
                .attribute("Value")
                .unwrap()
                .parse()
                .unwrap();
            times_by_group.entry(gname.clone()).or_default().push(t);
            let k = frames
                .iter()
                .position(|f| f.time_s == t)
                .expect("time of a written frame");
            let group = frames[k].group(&gname).unwrap();

            let topo = g.children().find(|n| n.has_tag_name("Topology")).unwrap();
            let n_elem: usize = topo.attribute("NumberOfElements").unwrap().parse().unwrap();
            assert_eq!(n_elem, group.rows(), "{gname} frame {k}");
            let (tt, npe, center) = match group.topology() {
                Topology::Points { .. } => ("Polyvertex", "1", "Node"),
                Topology::Lines { .. } => ("Polyline", "2", "Cell"),
                Topology::Triangles { .. } => ("Triangle", "3", "Cell"),
                Topology::None => unreachable!(),
            };
            assert_eq!(topo.attribute("TopologyType"), Some(tt));
            assert_eq!(topo.attribute("NodesPerElement"), Some(npe));
            if let Some(item) = topo.children().find(|n| n.has_tag_name("DataItem")) {
                let d = check_data_item(dir.path(), item);
                assert_eq!(d, vec![n_elem, npe.parse().unwrap()]);
                n_items += 1;
            } else {
                assert_eq!(
                    tt, "Polyvertex",
                    "only points may use the default connectivity"
                );
            }

            let geo = g.children().find(|n| n.has_tag_name("Geometry")).unwrap();
            assert_eq!(geo.attribute("GeometryType"), Some("XY"));
            let gd = check_data_item(
                dir.path(),
                geo.children().find(|n| n.has_tag_name("DataItem")).unwrap(),
            );
            assert_eq!(gd.len(), 2);
            assert_eq!(gd[1], 2);
            let vertex_group = match group.topology() {
                Topology::Lines { vertices, .. } | Topology::Triangles { vertices, .. } => {
                    vertices.as_str()
                }
                _ => gname.as_str(),
            };
            let n_vertices = frames[k].group(vertex_group).unwrap().rows();
            assert_eq!(gd[0], n_vertices);
            n_items += 1;

            let mut attrs = Vec::new();
            for a in g.children().filter(|n| n.has_tag_name("Attribute")) {
                assert_eq!(a.attribute("Center"), Some(center));
                let d = check_data_item(
                    dir.path(),
                    a.children().find(|n| n.has_tag_name("DataItem")).unwrap(),
                );
                // Node attributes have one row per point, cell attributes one per element.
                assert_eq!(d[0], if center == "Node" { gd[0] } else { n_elem });
                let ty = a.attribute("AttributeType").unwrap();
                assert_eq!(
                    ty,
                    match d.len() {
                        1 => "Scalar",
                        _ if d[1] == 2 && a.attribute("Name") != Some("cell_flags") => "Vector",
                        _ => "Matrix",
                    }
                );
                attrs.push(a.attribute("Name").unwrap().to_string());
                n_items += 1;
            }
            // Every non-geometry field is an attribute.
            let expected: Vec<String> = group
                .fields()
                .map(|(n, _)| n.to_string())
                .filter(|n| !group.topology().geometry_fields().contains(&n.as_str()))
                .collect();
            assert_eq!(attrs, expected, "{gname}");
        }
    }
    // Per-group time lists: grains and bonds in all 4 frames, VPs from frame 1, solid cells
    // skipping the empty frame 2; each strictly increasing.
    let t = |k: usize| frames[k].time_s;
    assert!(
        !times_by_group.contains_key("mesh_vertices"),
        "a Topology::None group is not drawn"
    );
    assert_eq!(times_by_group["grains"], (0..4).map(t).collect::<Vec<_>>());
    assert_eq!(times_by_group["bonds"], (0..4).map(t).collect::<Vec<_>>());
    assert_eq!(times_by_group["vps"], (1..4).map(t).collect::<Vec<_>>());
    assert_eq!(times_by_group["solid_cells"], vec![t(0), t(1), t(3)]);
    assert!(n_items > 40, "{n_items} data items checked");
}

#[test]
fn topology_errors_are_caught_before_writing() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("out.h5");
    let mut w = H5Writer::create(&path, &RunMeta::default()).unwrap();
    let grains = || {
        Group::new("grains", Topology::points("xy"))
            .unwrap()
            .with(
                "xy",
                Array::from_rows(&[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]),
            )
            .unwrap()
    };
    let cases: Vec<(Group, &str)> = vec![
        (
            Group::new("vps", Topology::triangles("grains", "xy", "tri"))
                .unwrap()
                .with("tri", Array::from_rows(&[[0u32, 1, 3]]))
                .unwrap(),
            "index 3",
        ),
        (
            Group::new("vps", Topology::triangles("grains", "xy", "tri"))
                .unwrap()
                .with("tri", Array::from_rows(&[[0.0, 1.0, 2.0]]))
                .unwrap(),
            "must be integer",
        ),
        (
            Group::new("vps", Topology::triangles("nodes", "xy", "tri"))
                .unwrap()
                .with("tri", Array::from_rows(&[[0u32, 1, 2]]))
                .unwrap(),
            "\"nodes\"",
        ),
        (
            Group::new("bonds", Topology::lines("grains", "xy", "pairs"))
                .unwrap()
                .with("p", Array::from_rows(&[[0u32, 1]]))
                .unwrap(),
            "\"pairs\" is missing",
        ),
        (
            Group::new("bonds", Topology::lines("grains", "pos", "pairs"))
                .unwrap()
                .with("pairs", Array::from_rows(&[[0u32, 1]]))
                .unwrap(),
            "\"pos\"",
        ),
    ];
    for (g, needle) in cases {
        let name = g.name().to_string();
        let f = Frame::new(0.0, 0).with(grains()).unwrap().with(g).unwrap();
        let e = w.write_frame(&f).unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains(needle) && msg.contains(&name), "{msg}");
    }
    // Points whose position is not n×2 f64.
    let bad = Group::new("grains", Topology::points("xy"))
        .unwrap()
        .with("xy", Array::from_vec(vec![0.0, 1.0]))
        .unwrap();
    let e = w
        .write_frame(&Frame::new(0.0, 0).with(bad).unwrap())
        .unwrap_err();
    assert!(e.to_string().contains("f64 n×2"), "{e}");
    // Nothing was written by the failed frames.
    assert!(w.frames().is_empty());
    drop(w);
    let xmf = std::fs::read_to_string(Path::new(&xdmf_path_for(&path))).unwrap();
    assert!(!xmf.contains("<Grid"), "{xmf}");
}
