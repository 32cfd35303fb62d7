//! Real sensor files through the CLI: `vantage perceive` and `vantage bench segment` on the three
//! OSD learn frames in data/osd (real Kinect frames, PCL's binary_compressed, labelled by hand).

use std::path::{Path, PathBuf};
use std::process::Command;

fn vantage() -> Command {
    Command::new(env!("CARGO_BIN_EXE_vantage"))
}

fn frame(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../data/osd")
        .join(name)
}

/// The labelled object k of a frame: its finite points and the hint the bench uses.
fn object(name: &str, k: u32) -> (Vec<usize>, cloud::Point) {
    let data = cloud::io::read_pcd(&frame(name)).unwrap();
    let labels = data.scalar("label").unwrap();
    let (_, idx, hint) = launcher::osd::labelled_objects(&data.points, labels)
        .into_iter()
        .find(|(j, _, _)| *j == k)
        .unwrap();
    (idx, hint)
}

/// `vantage perceive INPUT --hint HINT [--only segment] --out DIR` (its own cache in DIR), which
/// must succeed: what it printed and its perception.json.
fn perceived(
    input: &Path,
    hint: &str,
    only_segment: bool,
    dir: &Path,
) -> (String, serde_json::Value) {
    let mut cmd = vantage();
    cmd.arg("perceive").arg(input).arg(format!("--hint={hint}"));
    if only_segment {
        cmd.args(["--only", "segment"]);
    }
    let o = cmd
        .arg("--out")
        .arg(dir)
        .env("VANTAGE_CACHE", dir.join("cache"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let json =
        serde_json::from_slice(&std::fs::read(dir.join("perception.json")).unwrap()).unwrap();
    (String::from_utf8_lossy(&o.stdout).into_owned(), json)
}

#[test]
fn perceive_segments_a_real_kinect_frame_and_keeps_its_organisation() {
    let dir = tempfile::tempdir().unwrap();
    // learn36: cans and a mug on a table; object 2 stands alone.
    let (truth, hint) = object("learn36.pcd", 2);
    let hint = format!("{},{},{}", hint.x, hint.y, hint.z);
    let (_, json) = perceived(&frame("learn36.pcd"), &hint, true, dir.path());
    let seg = cloud::io::read_pcd(&dir.path().join("segments.pcd")).unwrap();
    assert_eq!((seg.width, seg.height), (640, 480));
    let labels: Vec<u32> = seg
        .scalar("label")
        .unwrap()
        .iter()
        .map(|&l| l as u32)
        .collect();
    // Input order kept: the points are the input's, NaN where it had NaN, labelled 0 there.
    let input = cloud::io::read_pcd(&frame("learn36.pcd")).unwrap();
    for (i, (p, q)) in seg.points.iter().zip(&input.points).enumerate() {
        assert!(p == q || (!p.is_finite() && !q.is_finite()), "point {i}");
        if !p.is_finite() {
            assert_eq!(labels[i], 0);
        }
    }
    let target: Vec<usize> = (0..labels.len()).filter(|&i| labels[i] == 2).collect();
    let iou = launcher::osd::iou(&target, &truth);
    assert!(iou > 0.8, "target IoU {iou:.3}");
    // The table is found and labelled, and there are obstacles (the other objects).
    assert!(labels.iter().filter(|&&l| l == 1).count() > 50_000);
    assert!(labels.iter().any(|&l| l >= 3));
    assert_eq!(json["frame"]["source"], "table_plane");
    assert!(json["obstacles"].as_array().unwrap().len() >= 2);
    assert_eq!(json["input"]["organised"], true);
    assert!(json["target"]["size"][2].as_f64().unwrap() > 0.03);
    assert!(
        json["registrations"].is_null(),
        "--only segment registers nothing"
    );
    // The overlay is the organised image.
    let png = std::fs::read(dir.path().join("overlay.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    let (w, h) = (
        u32::from_be_bytes(png[16..20].try_into().unwrap()),
        u32::from_be_bytes(png[20..24].try_into().unwrap()),
    );
    assert_eq!((w, h), (640, 480));
}

#[test]
fn perceive_gives_clear_errors_for_bad_clouds_and_hints() {
    let dir = tempfile::tempdir().unwrap();
    let run = |cloud: &Path, hint: &str| {
        let o = vantage()
            .arg("perceive")
            .arg(cloud)
            .arg(format!("--hint={hint}"))
            .args(["--only", "segment", "--out"])
            .arg(dir.path().join("out"))
            .output()
            .unwrap();
        assert!(!o.status.success());
        String::from_utf8_lossy(&o.stderr).to_string()
    };
    let no_xyz = dir.path().join("no_xyz.pcd");
    std::fs::write(
        &no_xyz,
        "FIELDS a b\nSIZE 4 4\nTYPE F F\nWIDTH 1\nDATA ascii\n1 2\n",
    )
    .unwrap();
    let e = run(&no_xyz, "0,0,1");
    assert!(e.contains("no_xyz.pcd") && e.contains("x, y and z"), "{e}");

    let nan = dir.path().join("nan.pcd");
    let pts = vec![cloud::Point::new(f32::NAN, f32::NAN, f32::NAN); 100];
    cloud::io::write_pcd(&nan, &pts, cloud::io::PcdEncoding::Binary).unwrap();
    let e = run(&nan, "0,0,1");
    assert!(e.contains("none of its 100 points is finite"), "{e}");

    let e = run(&frame("learn36.pcd"), "5,5,5");
    assert!(
        e.contains("from the nearest point") && e.contains("frame"),
        "{e}"
    );

    // Points on a line: no plane.
    let line = dir.path().join("line.pcd");
    let pts: Vec<cloud::Point> = (0..2000)
        .map(|i| cloud::Point::new(0.0, 0.0, 0.5 + i as f32 * 1e-3))
        .collect();
    cloud::io::write_pcd(&line, &pts, cloud::io::PcdEncoding::Binary).unwrap();
    let e = run(&line, "0,0,1");
    assert!(e.contains("table plane"), "{e}");

    let e = run(&frame("learn36.pcd"), "1,2");
    assert!(e.contains("--hint") && e.contains("3"), "{e}");
}

#[test]
fn bench_segment_scores_every_labelled_object() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("osd.json");
    let o = vantage()
        .args(["bench", "segment", "--osd"])
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("../data/osd"))
        .args(["--split", "learn", "--json"])
        .arg(&json)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("OSD learn: 3 frames"), "{text}");
    let runs: Vec<launcher::osd::OsdRun> =
        serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    // Every object of ≥ 200 points in every frame is scored once.
    let expected: usize = ["learn20.pcd", "learn21.pcd", "learn36.pcd"]
        .iter()
        .map(|f| {
            let d = cloud::io::read_pcd(&frame(f)).unwrap();
            launcher::osd::labelled_objects(&d.points, d.scalar("label").unwrap()).len()
        })
        .sum();
    assert_eq!(runs[0].objects.len(), expected);
    assert!(runs[0].objects.iter().all(|o| (0.0..=1.0).contains(&o.iou)));
    // learn36's object standing alone is found (its touching cans and learn20's stacked boxes
    // are the known weak cases: merged with their neighbour).
    let lone = runs[0]
        .objects
        .iter()
        .find(|o| o.frame == "learn36" && o.object == 2)
        .unwrap();
    assert!(lone.iou >= 0.8, "{lone:?}");
    // learn21's three stacked boxes are parted at their concave creases by default, and one
    // segment with the convexity split off.
    let stacked = |runs: &[launcher::osd::OsdRun], k: u32| {
        runs[0]
            .objects
            .iter()
            .find(|o| o.frame == "learn21" && o.object == k)
            .unwrap()
            .iou
    };
    for k in [2, 3] {
        assert!(
            stacked(&runs, k) >= 0.85,
            "learn21 object {k}: {}",
            stacked(&runs, k)
        );
    }
    let params = dir.path().join("convexity.toml");
    std::fs::write(&params, "[segmenter.convexity]\nenabled = false\n").unwrap();
    let o = vantage()
        .args(["bench", "segment", "--osd"])
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("../data/osd"))
        .arg("--params")
        .arg(&params)
        .arg("--json")
        .arg(&json)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let runs: Vec<launcher::osd::OsdRun> =
        serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    assert!(stacked(&runs, 2) < 0.5 && stacked(&runs, 3) < 0.5);
}

/// `perceive`'s labels of a run, from its segments.pcd.
fn labels_of(dir: &Path) -> Vec<u32> {
    cloud::io::read_pcd(&dir.join("segments.pcd"))
        .unwrap()
        .scalar("label")
        .unwrap()
        .iter()
        .map(|&l| l as u32)
        .collect()
}

fn perceive(cloud: &Path, hint: cloud::Point, extra: &[String], out: &Path) {
    let o = vantage()
        .arg("perceive")
        .arg(cloud)
        .arg(format!("--hint={},{},{}", hint.x, hint.y, hint.z))
        .args(extra)
        .args(["--only", "segment", "--out"])
        .arg(out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn a_camera_pose_gives_the_world_frame_and_the_same_segments() {
    // The table frame perceive finds by itself, handed to it as a camera pose: the same labels,
    // and the frame reported as the camera pose's.
    let dir = tempfile::tempdir().unwrap();
    let (_, hint) = object("learn36.pcd", 2);
    perceive(&frame("learn36.pcd"), hint, &[], &dir.path().join("a"));
    let data = cloud::io::read_pcd(&frame("learn36.pcd")).unwrap();
    let (iso, _) = segmenter::table_frame(&data.points, &Default::default()).unwrap();
    let (t, q) = (iso.translation.vector, iso.rotation.quaternion());
    let pose = format!(
        "--camera-pose={},{},{},{},{},{},{}",
        t.x, t.y, t.z, q.i, q.j, q.k, q.w
    );
    perceive(&frame("learn36.pcd"), hint, &[pose], &dir.path().join("b"));
    let (a, b) = (
        labels_of(&dir.path().join("a")),
        labels_of(&dir.path().join("b")),
    );
    let same = a.iter().zip(&b).filter(|(x, y)| x == y).count();
    assert!(
        same as f64 >= 0.999 * a.len() as f64,
        "{same} of {}",
        a.len()
    );
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("b/perception.json")).unwrap())
            .unwrap();
    assert_eq!(json["frame"]["source"], "camera_pose");
}

#[test]
fn an_unorganised_ply_cloud_is_perceived_with_a_top_view() {
    // learn36's finite points as a PLY (no organisation, no NaN): the same target, and the
    // overlay is a top view rather than a 640 × 480 image.
    let dir = tempfile::tempdir().unwrap();
    let data = cloud::io::read_pcd(&frame("learn36.pcd")).unwrap();
    let finite: Vec<usize> = (0..data.points.len())
        .filter(|&i| data.points[i].is_finite())
        .collect();
    let pts: Vec<cloud::Point> = finite.iter().map(|&i| data.points[i]).collect();
    let ply = dir.path().join("learn36.ply");
    let mesh = cloud::io::PlyData {
        vertices: pts.clone(),
        faces: Vec::new(),
    };
    cloud::io::write_ply(&ply, &mesh, cloud::io::PlyEncoding::BinaryLittleEndian).unwrap();
    let (truth, hint) = object("learn36.pcd", 2);
    perceive(&ply, hint, &[], &dir.path().join("out"));
    let labels = labels_of(&dir.path().join("out"));
    assert_eq!(labels.len(), pts.len());
    let target: Vec<usize> = (0..labels.len())
        .filter(|&k| labels[k] == 2)
        .map(|k| finite[k])
        .collect();
    let iou = launcher::osd::iou(&target, &truth);
    assert!(iou > 0.8, "target IoU {iou:.3}");
    let png = std::fs::read(dir.path().join("out/overlay.png")).unwrap();
    let w = u32::from_be_bytes(png[16..20].try_into().unwrap());
    assert_ne!(w, 640, "a top view, not the camera image");
}

/// PCL's own tutorial frame of a mug on a table (data/pcl: a stereo camera's, not OSD's Kinect,
/// nothing here modelled the mug): one view perceived whole with the built-in database.
#[test]
fn perceive_recognises_the_mug_of_pcls_tutorial_scene() {
    let dir = tempfile::tempdir().unwrap();
    let input = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../data/pcl/table_scene_mug_stereo_textured.pcd");
    // A point on the mug's body (pixel 380, 300), in the camera frame.
    let (_, json) = perceived(&input, "0.0447,0.0570,0.7167", false, dir.path());
    assert_eq!(json["frame"]["source"], "table_plane");
    // A mug is about 11 cm high.
    let height = json["target"]["size"][2].as_f64().unwrap();
    assert!((0.09..0.13).contains(&height), "target height {height}");
    // The mug fits within a few millimetres, every other class clearly worse.
    let fits = json["registrations"].as_array().unwrap();
    let error_of = |class: &str| {
        fits.iter()
            .filter(|f| f["class"] == class)
            .map(|f| f["error"].as_f64().unwrap())
            .fold(f64::INFINITY, f64::min)
    };
    let mug = error_of("mug");
    assert!(mug < 0.005, "mug error {mug}");
    for f in fits.iter().filter(|f| f["class"] != "mug") {
        let e = f["error"].as_f64().unwrap();
        assert!(
            e > 2.0 * mug,
            "{} fits at {e}, the mug at {mug}",
            f["class"]
        );
    }
    let next = &json["next"];
    assert_eq!(next["action"], "grasp", "{next}");
    assert_eq!(next["class"], "mug", "{next}");
    assert!(next["confidence"].as_f64().unwrap() >= 0.9, "{next}");
}

/// A box (OSD learn20, object 3) perceived with the built-in database, which holds no box: no
/// hypothesis, no grasp, and the output says that nothing fits rather than leaving a bare zero.
#[test]
fn perceive_says_when_no_class_of_the_database_fits_the_target() {
    let dir = tempfile::tempdir().unwrap();
    let (_, hint) = object("learn20.pcd", 3);
    let hint = format!("{},{},{}", hint.x, hint.y, hint.z);
    let (stdout, json) = perceived(&frame("learn20.pcd"), &hint, false, dir.path());
    assert!(
        stdout.contains("no class of the database fits the target: the closest,"),
        "{stdout}"
    );
    assert_eq!(json["hypotheses"].as_array().unwrap().len(), 0);
    assert_ne!(json["next"]["action"], "grasp", "{}", json["next"]);
}
