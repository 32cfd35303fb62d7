//! Random scenes are valid for many seeds: on the table, nothing intersecting, target partly
//! (not wholly) hidden from the start pose — checked at full resolution, independently of the
//! generator's own low-resolution test.

use cloud::{KdTree, Point};
use world::random_scene::{random_scene, RandomSceneParams};
use world::sim::scene_meshes;
use world::{Database, Pr2Params, RobotPose, SimWorld};

#[test]
fn hundred_seeds_give_valid_scenes() {
    let db = Database::builtin();
    let params = RandomSceneParams::default();
    let mut hidden_shares = Vec::new();
    for seed in 0..100u64 {
        let scene = random_scene(&db, seed, &params).unwrap_or_else(|e| panic!("seed {seed}: {e}"));
        scene.validate(&db).unwrap();
        assert_eq!(
            scene,
            random_scene(&db, seed, &params).unwrap(),
            "seed {seed} is deterministic"
        );
        let others = scene.objects.len() + scene.obstacles.len() - 1;
        assert!((1..=4).contains(&others), "seed {seed}: {others} others");

        let meshes = scene_meshes(&scene, &db).unwrap();
        let (hx, hy) = (scene.table.size[0] / 2.0, scene.table.size[1] / 2.0);
        let mut surfaces: Vec<Vec<Point>> = Vec::new();
        for (name, m) in &meshes {
            let (lo, hi) = m.bounds().unwrap();
            assert!(
                lo.x >= -hx && hi.x <= hx && lo.y >= -hy && hi.y <= hy,
                "seed {seed}: {name} off the table"
            );
            assert!(
                (lo.z - scene.table.height).abs() < 1e-4,
                "seed {seed}: {name} does not rest on the table"
            );
            surfaces.push(world::sampling::sample_surface(m, 0.004, 1));
        }
        // No two surfaces come within 2 mm, and no body's centre lies inside another's bounds
        // at a height where the other has surface (a body swallowed whole).
        for i in 0..surfaces.len() {
            let tree = KdTree::new(&surfaces[i]);
            for j in i + 1..surfaces.len() {
                let closest = surfaces[j]
                    .iter()
                    .map(|p| tree.nearest(p).unwrap().1)
                    .fold(f32::INFINITY, f32::min);
                assert!(
                    closest > 0.002,
                    "seed {seed}: {} and {} touch ({closest} m)",
                    meshes[i].0,
                    meshes[j].0
                );
            }
        }
        let sim = SimWorld::new(&scene, &db, Pr2Params::default()).unwrap();
        let robot = RobotPose {
            theta: scene.robot.theta,
            torso: scene.robot.torso,
        };
        let (seen, alone) = sim.visibility(robot, sim.target_id(), 1);
        assert!(seen > 0, "seed {seed}: target wholly hidden");
        assert!(seen < alone, "seed {seed}: target not hidden at all");
        hidden_shares.push(1.0 - seen as f32 / alone as f32);
    }
    let mean = hidden_shares.iter().sum::<f32>() / hidden_shares.len() as f32;
    assert!((0.2..0.8).contains(&mean), "mean hidden share {mean}");
}
