#[test]
fn explore2() {
    use cloud::Point;
    use registrar::*;
    use world::*;
    let db = Database::builtin();
    let params = RegistrarParams::default();
    let reg = Registrar::new(&db, params.clone());
    let scene = builtin_scene("scene1").unwrap();
    let sim = SimWorld::new(&scene, &db, Pr2Params::default()).unwrap();
    let scan = sim.scan(
        RobotPose {
            theta: 0.0,
            torso: 0.33,
        },
        0,
    );
    let pts: Vec<Point> = scan
        .points
        .iter()
        .zip(&scan.truth)
        .filter(|(_, &t)| t == sim.target_id())
        .map(|(p, _)| *p)
        .collect();
    let sensor = Point::from(scan.sensor_pose.translation.vector);
    for _ in 0..2 {
        let t0 = std::time::Instant::now();
        let d = registrar::template::describe(&pts, &sensor, &params);
        let t1 = t0.elapsed();
        let mut per = Vec::new();
        for tmpl in &reg.templates {
            let t = std::time::Instant::now();
            let s = registrar::align::sac_ia(&d, 0.75, tmpl, &params, 1);
            let ts = t.elapsed();
            let pose = registrar::align::icp(&d.points, 0.75, tmpl, s.unwrap().0, &params);
            let ti = t.elapsed();
            let _f = registrar::align::fitness(&d.points, 0.75, tmpl, &pose, &params);
            per.push((ts, ti, t.elapsed()));
        }
        eprintln!(
            "describe {:?} ({} pts); per class (sac, +icp, +fit): {:?}",
            t1,
            d.points.len(),
            per
        );
    }
}
