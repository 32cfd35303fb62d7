//! The `belief` binary as its own process: registrations and segments in, the same
//! hypotheses and probabilities out as the library computes, step after step.

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use belief::{class_models, Belief, BeliefParams, Camera, Candidate, Observation};
use cloud::Point;
use wire::messages::{
    BeliefHeader, HypothesisRecord, LabelledPoint, Registration, RegistrationsHeader,
    SegmentsHeader, Stamp, Transform, WirePoint, WirePose2, LABEL_OBSTACLE_BASE, LABEL_TABLE,
    LABEL_TARGET,
};
use wire::services::{BELIEF, REGISTRATIONS, SEGMENTS};
use wire::{Inbox, Outbox, Services};
use world::{builtin_scene, Database, Pr2Params, RobotPose, SimWorld};

#[test]
fn belief_process_matches_the_library() {
    let prefix = format!("vantage-belief-test-{}", std::process::id());
    let services = Services::new(&prefix).unwrap();
    let segments = Outbox::<LabelledPoint, SegmentsHeader>::open(&services, &SEGMENTS).unwrap();
    let registrations =
        Outbox::<Registration, RegistrationsHeader>::open(&services, &REGISTRATIONS).unwrap();
    let beliefs = Inbox::<HypothesisRecord, BeliefHeader>::open(&services, &BELIEF).unwrap();
    let child = Command::new(env!("CARGO_BIN_EXE_belief"))
        .args(["--prefix", &prefix])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let mut child = wire::stage::ChildGuard(child);
    let start = Instant::now();
    while registrations.subscribers() == 0 || segments.subscribers() == 0 {
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "the belief never subscribed"
        );
        std::thread::sleep(Duration::from_millis(20));
    }

    let db = Database::builtin();
    let models = class_models(&db);
    let params = BeliefParams::default();
    let scene = builtin_scene("scene1").unwrap();
    let sim = SimWorld::new(&scene, &db, Pr2Params::default()).unwrap();
    let pan = db.index_of("frying_pan").unwrap();
    let bowl = db.index_of("bowl").unwrap();
    // Registrations as the registrar gives them when only the pan's body is seen.
    let candidates = [
        Candidate {
            class_index: pan,
            pose: scene.target().pose().rotated_about([0.0, 0.0], 0.3),
            error: 0.003,
            symmetry_labels: 2,
        },
        Candidate {
            class_index: bowl,
            pose: scene.target().pose(),
            error: 0.018,
            symmetry_labels: 2,
        },
    ];
    let cam = Pr2Params::default().camera;
    let mut library: Option<Belief> = None;
    for (k, theta) in [0.0f32, 1.2].iter().enumerate() {
        let seq = k as u64 + 1;
        let scan = sim.scan(
            RobotPose {
                theta: *theta,
                torso: 0.1,
            },
            seq,
        );
        // Ground-truth segments: target, the other bodies as obstacles, a tenth of the table.
        let target = scan.points_of(sim.target_id());
        let obstacles: Vec<Point> = (2..=sim.body_count() as u16)
            .flat_map(|id| scan.points_of(id))
            .collect();
        let table: Vec<Point> = scan
            .points_of(world::sim::TABLE_ID)
            .into_iter()
            .step_by(10)
            .collect();
        let mut labelled: Vec<LabelledPoint> = target
            .iter()
            .map(|p| LabelledPoint {
                point: WirePoint(*p),
                label: LABEL_TARGET,
            })
            .collect();
        labelled.extend(obstacles.iter().map(|p| LabelledPoint {
            point: WirePoint(*p),
            label: LABEL_OBSTACLE_BASE,
        }));
        labelled.extend(table.iter().map(|p| LabelledPoint {
            point: WirePoint(*p),
            label: LABEL_TABLE,
        }));
        let t = scan.sensor_pose.translation.vector;
        let q = scan.sensor_pose.rotation.coords;
        let header = SegmentsHeader {
            stamp: Stamp::new(seq, seq),
            sensor_pose: Transform {
                translation: [t.x, t.y, t.z],
                rotation_xyzw: [q.x, q.y, q.z, q.w],
            },
            table_plane: [0.0, 0.0, 1.0, -scene.table.height],
            ..Default::default()
        };
        segments
            .send(header, labelled.len(), |i| labelled[i])
            .unwrap();
        registrations
            .send(
                RegistrationsHeader {
                    stamp: Stamp::new(seq, seq),
                },
                candidates.len(),
                |i| Registration {
                    class_index: candidates[i].class_index as u32,
                    pose: WirePose2::from(candidates[i].pose),
                    fitness: candidates[i].error,
                    correspondences: 100,
                    symmetry_labels: candidates[i].symmetry_labels,
                },
            )
            .unwrap();
        let deadline = Instant::now() + Duration::from_secs(30);
        let (h, records) = loop {
            assert!(Instant::now() < deadline, "no belief for seq {seq}");
            if let Some(s) = beliefs.next(Duration::from_millis(500)).unwrap() {
                break (*s.user_header(), s.payload().to_vec());
            }
        };
        // The library on the same inputs.
        let b = library.get_or_insert_with(|| Belief::spawn(&candidates, &models, &params));
        let obs = Observation {
            target: &target,
            obstacle_points: &obstacles,
            primitives: &[],
            table_points: &table,
            table_z: scene.table.height,
            camera: Camera::new(scan.sensor_pose, &cam),
        };
        b.update(&obs, &models, &params);
        assert_eq!(h.stamp.seq, seq);
        assert_eq!(h.step as usize, b.steps);
        assert_eq!(
            records.len(),
            b.hypotheses.len(),
            "8 pan rotations and a bowl"
        );
        assert!(
            (h.mass as f64 - b.mass()).abs() < 1e-6,
            "mass {} vs {}",
            h.mass,
            b.mass()
        );
        for (r, x) in records.iter().zip(&b.hypotheses) {
            assert_eq!(r.class_index as usize, x.class_index);
            assert!((r.probability - x.p).abs() <= 1e-6 * x.p.max(1e-12) + 1e-12);
            assert_eq!(r.prior_flags, x.prior_flags);
        }
    }
    assert!(child.terminate().unwrap().success());
}
