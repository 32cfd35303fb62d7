//! The object database: symmetry labels against geometric truth, loading users' meshes.

use cloud::Point;
use world::symmetry::{ASYMMETRIC, REVOLVE};
use world::{Database, DatabaseParams};

/// Share of the points selected by `select` that carry `label`.
fn share(points: &[Point], labels: &[u8], select: impl Fn(&Point) -> bool, label: u8) -> f32 {
    let chosen: Vec<u8> = points
        .iter()
        .zip(labels)
        .filter(|(p, _)| select(p))
        .map(|(_, l)| *l)
        .collect();
    assert!(!chosen.is_empty(), "the selection is empty");
    chosen.iter().filter(|&&l| l == label).count() as f32 / chosen.len() as f32
}

#[test]
fn builtin_pan_handle_is_asymmetric_and_body_symmetric() {
    let db = Database::builtin();
    let pan = db.get("frying_pan").unwrap();
    let r = |p: &Point| p.x.hypot(p.y);
    // Geometric truth: the body ends at r = 13 cm, the handle runs along +x beyond it.
    let handle = share(&pan.points, &pan.labels, |p| r(p) > 0.14, ASYMMETRIC);
    let body = share(
        &pan.points,
        &pan.labels,
        |p| r(p) < 0.125 && !(p.x > 0.0 && p.y.abs() < 0.02),
        REVOLVE,
    );
    assert!(handle > 0.99, "handle asymmetric share {handle}");
    assert!(body > 0.99, "body symmetric share {body}");
    assert!(!pan.symmetric_whole());
    for name in ["bowl", "drinking_glass", "plate"] {
        assert!(
            db.get(name).unwrap().symmetric_whole(),
            "{name} is symmetric as a whole"
        );
    }
    for name in ["frying_pan", "saucepan", "mug"] {
        let o = db.get(name).unwrap();
        assert!(!o.symmetric_whole(), "{name} has a handle");
        assert_eq!(o.grasps.len(), 1, "{name} gets one handle grasp");
    }
    assert_eq!(
        db.get("bowl").unwrap().grasps.len(),
        8,
        "rim grasps around a bowl"
    );
}

/// A round cylinder with a lug on its side. A lug that stands 4 mm proud (a scan's dent or bump)
/// cannot tell one yaw from another and must not make the object asymmetric; one that stands
/// 25 mm proud (a short handle) must stay an asymmetric part.
#[test]
fn a_small_asymmetric_part_is_symmetric_and_a_large_one_is_not() {
    let model = |proud: f32| {
        let (radius, into_wall) = (0.04, 0.005);
        let mut mesh = world::mesh::cylinder(radius, 0.1, 48);
        let lug = world::mesh::cuboid([proud + into_wall, 0.015, 0.015]).transformed(
            &nalgebra::Isometry3::translation(
                radius - into_wall + (proud + into_wall) / 2.0,
                0.0,
                0.05,
            ),
        );
        mesh.append(&lug);
        world::ObjectModel::from_mesh("lugged", mesh, None, Vec::new(), &DatabaseParams::default())
            .unwrap()
    };
    let small = model(0.004);
    assert!(small.axis.is_some(), "the cylinder's axis is found");
    assert!(small.symmetric_whole(), "a 4 mm lug leaves it symmetric");
    assert_eq!(small.grasps.len(), 8, "rim grasps, as for a glass");
    let large = model(0.025);
    assert!(!large.symmetric_whole(), "a 25 mm lug is a part");
    let lug = share(&large.points, &large.labels, |p| p.x > 0.045, ASYMMETRIC);
    assert!(lug > 0.99, "the lug's asymmetric share {lug}");
}

/// The built-in mug written as an OBJ in centimetres with +y up, its axis off the origin:
/// loading it through a manifest must find the axis and label the handle.
#[test]
fn loaded_mesh_finds_its_axis_and_labels() {
    let dir = tempfile::tempdir().unwrap();
    let mug = world::builtin::builtin_mesh("mug").unwrap();
    let (ox, oz) = (3.0f32, -2.0f32); // axis at x = 3 cm, z = −2 cm in the mesh frame
    let mut obj = String::from("# mug, cm, y up\n");
    for v in &mug.vertices {
        // object frame (x, y, z) → mesh frame with y up: (x, z, −y), scaled to cm and shifted.
        obj.push_str(&format!(
            "v {} {} {}\n",
            v.x * 100.0 + ox,
            v.z * 100.0 + 5.0,
            -v.y * 100.0 + oz
        ));
    }
    for t in &mug.triangles {
        obj.push_str(&format!("f {} {} {}\n", t[0] + 1, t[1] + 1, t[2] + 1));
    }
    std::fs::write(dir.path().join("mug.obj"), obj).unwrap();
    std::fs::write(
        dir.path().join("db.toml"),
        "[[object]]\nname = \"my_mug\"\nmesh = \"mug.obj\"\nscale = 0.01\nup = \"y\"\n",
    )
    .unwrap();
    let db =
        Database::from_manifest(&dir.path().join("db.toml"), &DatabaseParams::default()).unwrap();
    let m = db.get("my_mug").unwrap();
    let axis = m.axis.expect("an axis is found");
    // up = y maps mesh (x, y, z) to (x, −z, y): the axis lands at (0.03, 0.02).
    assert!(
        (axis[0] - 0.03).abs() < 0.002 && (axis[1] - 0.02).abs() < 0.002,
        "axis {axis:?}"
    );
    let lowest = m
        .mesh
        .vertices
        .iter()
        .map(|v| v.z)
        .fold(f32::INFINITY, f32::min);
    assert!(lowest.abs() < 1e-6, "rests on z = 0");
    let r = |p: &Point| (p.x - 0.03).hypot(p.y - 0.02);
    let handle = share(&m.points, &m.labels, |p| r(p) > 0.05, ASYMMETRIC);
    let body = share(
        &m.points,
        &m.labels,
        |p| r(p) < 0.038 && p.z > 0.01,
        REVOLVE,
    );
    assert!(handle > 0.99, "handle {handle}");
    assert!(body > 0.97, "body {body}");
}

#[test]
fn manifest_errors_name_file_and_field() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("db.toml");
    std::fs::write(&p, "[[object]]\nname = \"x\"\nmesh = \"missing.stl\"\n").unwrap();
    let msg = Database::from_manifest(&p, &DatabaseParams::default())
        .unwrap_err()
        .to_string();
    assert!(msg.contains("missing.stl"), "{msg}");

    std::fs::write(
        &p,
        "[[object]]\nname = \"x\"\nmesh = \"a.stl\"\nup = \"w\"\n",
    )
    .unwrap();
    let msg = Database::from_manifest(&p, &DatabaseParams::default())
        .unwrap_err()
        .to_string();
    assert!(msg.contains("db.toml") && msg.contains("up"), "{msg}");

    std::fs::write(
        &p,
        "[[object]]\nname = \"x\"\nmesh = \"a.stl\"\nscale = -1\n",
    )
    .unwrap();
    std::fs::write(dir.path().join("a.stl"), "solid a\nendsolid a\n").unwrap();
    let msg = Database::from_manifest(&p, &DatabaseParams::default())
        .unwrap_err()
        .to_string();
    assert!(msg.contains("scale must be positive"), "{msg}");
}

/// An OBJ box `size` (mesh units) with its lowest corner at `corner`.
fn box_obj(size: [f32; 3], corner: [f32; 3]) -> String {
    let mut obj = String::new();
    for k in 0..8 {
        let v: Vec<f32> = (0..3)
            .map(|a| corner[a] + if k >> a & 1 == 1 { size[a] } else { 0.0 })
            .collect();
        obj.push_str(&format!("v {} {} {}\n", v[0], v[1], v[2]));
    }
    // Two triangles per face, vertices numbered by their bits (x 1, y 2, z 4), from 1.
    let faces = [
        [0, 1, 3, 2],
        [4, 6, 7, 5],
        [0, 4, 5, 1],
        [2, 3, 7, 6],
        [0, 2, 6, 4],
        [1, 5, 7, 3],
    ];
    for f in faces {
        obj.push_str(&format!("f {} {} {}\n", f[0] + 1, f[1] + 1, f[2] + 1));
        obj.push_str(&format!("f {} {} {}\n", f[0] + 1, f[2] + 1, f[3] + 1));
    }
    obj
}

#[test]
fn a_mesh_that_cannot_be_an_object_on_a_table_says_why() {
    let dir = tempfile::tempdir().unwrap();
    let manifest = dir.path().join("db.toml");
    let load = |obj: String| {
        std::fs::write(dir.path().join("thing.obj"), obj).unwrap();
        std::fs::write(
            &manifest,
            "[[object]]\nname = \"thing\"\nmesh = \"thing.obj\"\n",
        )
        .unwrap();
        Database::from_manifest(&manifest, &DatabaseParams::default()).map(|db| db.objects.len())
    };
    // A 8 × 8 × 10 cm box is fine, in metres.
    assert_eq!(
        load(box_obj([0.08, 0.08, 0.1], [-0.04, -0.04, 0.0])).unwrap(),
        1
    );
    // The same in millimetres: 100 m high. Named, with the scale that fixes it.
    let msg = load(box_obj([80.0, 80.0, 100.0], [-40.0, -40.0, 0.0]))
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("thing") && msg.contains("millimetres") && msg.contains("0.001"),
        "{msg}"
    );
    // A 20 cm pot modelled in centimetres: 20 units, and the centimetre hint, not ×0.001.
    let msg = load(box_obj([20.0, 20.0, 15.0], [-10.0, -10.0, 0.0]))
        .unwrap_err()
        .to_string();
    assert!(msg.contains("centimetres") && msg.contains("0.01"), "{msg}");
    // A sheet: no height.
    let msg = load(box_obj([0.1, 0.1, 0.0], [-0.05, -0.05, 0.0]))
        .unwrap_err()
        .to_string();
    assert!(msg.contains("flat") && msg.contains("`up`"), "{msg}");
    // Exported where it stood in a room, 2 m from its origin.
    let msg = load(box_obj([0.08, 0.08, 0.1], [2.0, 0.0, 0.0]))
        .unwrap_err()
        .to_string();
    assert!(msg.contains("origin"), "{msg}");
    // Far too small: scaled twice.
    let msg = load(box_obj([0.00008, 0.00008, 0.0001], [0.0; 3]))
        .unwrap_err()
        .to_string();
    assert!(msg.contains("smaller"), "{msg}");
}
