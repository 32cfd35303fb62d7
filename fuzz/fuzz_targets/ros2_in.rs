//! What `ros2source` takes off DDS (`vantage run --source ros2:TOPIC`): arbitrary sample bytes
//! as a `sensor_msgs/PointCloud2` and as a `tf2_msgs/TFMessage`, and each transform decoded
//! put into a tf tree and looked up: a counted rejection, never a panic. The input is given
//! the CDR little-endian header the DDS reader puts in front of a sample.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let mut bytes = vec![0, 1, 0, 0];
    bytes.extend_from_slice(data);
    let mut intake = wire::log::ros_in::Intake::default();
    match wire::log::ros_in::cloud_sample(&bytes) {
        Ok(c) => {
            assert_eq!(
                c.points.len(),
                c.message.width as usize * c.message.height as usize
            );
            intake.used += 1;
        }
        Err(r) => intake.reject(&r),
    }
    if let Ok(tf) = wire::log::ros_in::tf_sample(&bytes) {
        let mut tree = wire::log::tf::TfTree::default();
        for t in &tf.transforms {
            let _ = tree.insert(t, false);
        }
        for t in &tf.transforms {
            let _ = tree.lookup(&t.child_frame_id, None, t.header.stamp.ns());
        }
    }
    let _ = intake.line();
});
