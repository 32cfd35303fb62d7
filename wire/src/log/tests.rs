//! Every service's message survives the log bit for bit; a file cut short reads up to its last
//! flushed chunk and recovers into a whole one.

use super::*;
use crate::messages::*;
use cloud::Point;

fn stamp(seq: u64) -> Stamp {
    Stamp {
        publish_ns: 1_000 + seq,
        ..Stamp::new(seq, 5_000_000_123 + seq)
    }
}

fn pose() -> Transform {
    Transform {
        translation: [0.1, -0.7, 1.3],
        rotation_xyzw: [0.1, 0.2, 0.3, 0.927_361_8],
    }
}

/// One message of each service, with awkward values (NaN-free, but not round in decimal).
fn one_of_each(seq: u64) -> Vec<LogMessage> {
    let points: Vec<WirePoint> = (0..1000)
        .map(|i| {
            WirePoint(Point::new(
                i as f32 / 7.0,
                -(i as f32) / 3.0,
                0.75 + i as f32 * 1e-4,
            ))
        })
        .collect();
    let mut seg = SegmentsHeader {
        stamp: stamp(seq),
        sensor_pose: pose(),
        table_plane: [0.001, -0.002, 0.999_99, -0.75],
        robot_theta: 0.4,
        robot_torso: 0.1,
        primitive_count: 2,
        status: 0,
        hint: [0.01, 0.02, 0.8],
        ..Default::default()
    };
    seg.primitives[0] = cloud::Primitive::Sphere {
        center: [0.1, 0.2, 0.8],
        radius: 0.05,
        z_min: 0.75,
        z_max: 0.85,
    }
    .into();
    seg.primitives[1] = cloud::Primitive::Box {
        center: [-0.1, 0.2],
        half_extents: [0.05, 0.02],
        yaw: 0.3,
        z_min: 0.75,
        z_max: 1.0,
    }
    .into();
    vec![
        LogMessage::Scan(Owned {
            header: ScanHeader {
                stamp: stamp(seq),
                robot_theta: -0.2,
                robot_torso: 0.33,
                sensor_pose: pose(),
                target_hint: [0.01, 0.02, 0.8],
            },
            payload: points.clone(),
        }),
        LogMessage::Segments(Owned {
            header: seg,
            payload: points
                .iter()
                .enumerate()
                .map(|(i, p)| LabelledPoint {
                    point: *p,
                    label: (i % 4) as u32,
                })
                .collect(),
        }),
        LogMessage::Registrations(Owned {
            header: RegistrationsHeader { stamp: stamp(seq) },
            payload: (0..6)
                .map(|k| Registration {
                    class_index: k,
                    pose: WirePose2 {
                        x: 0.01 * k as f32,
                        y: -0.3,
                        yaw: 1.0 / 3.0,
                    },
                    fitness: 0.004,
                    correspondences: 321,
                    symmetry_labels: 0b11,
                })
                .collect(),
        }),
        LogMessage::Belief(Owned {
            header: BeliefHeader {
                stamp: stamp(seq),
                mass: 0.3,
                utility: 0.7,
                step: 2,
                initial_count: 18,
            },
            payload: (0..18)
                .map(|k| HypothesisRecord {
                    class_index: k % 6,
                    pose: WirePose2 {
                        x: 0.1,
                        y: 0.2,
                        yaw: k as f32 * 0.785,
                    },
                    probability: 1.0 / 18.0 * 0.123_456_789,
                    last_weight: 0.9,
                    prior_flags: k % 3,
                    asymmetric_seen: k % 2,
                    moved: k % 5 / 4,
                    anchor: WirePose2 {
                        x: 0.1,
                        y: 0.2,
                        yaw: (k / 8 * 8) as f32 * 0.785,
                    },
                    fitted: 0b1011 >> (k % 3),
                    misfitted: k % 4,
                })
                .collect(),
        }),
        LogMessage::Command(Owned {
            header: CommandHeader {
                stamp: stamp(seq),
                kind: CommandKind::Grasp as u32,
                theta: 0.6,
                torso: 0.2,
                expected_gain: 0.0,
                cost: 3.1,
                class_index: 2,
                pose: WirePose2 {
                    x: 0.05,
                    y: -0.02,
                    yaw: 0.6,
                },
                grasp_pose: pose(),
                confidence: 0.93,
            },
            payload: b"why not".to_vec(),
        }),
    ]
}

fn write(path: &std::path::Path, seqs: std::ops::Range<u64>, flush_each: bool) -> Vec<LogMessage> {
    let mut w = LogWriter::create(path, vec!["mug".into(), "pan".into()]).unwrap();
    w.metadata(
        "graph",
        [("toml".to_string(), "[[node]]\nname = \"x\"\n".to_string())].into(),
    )
    .unwrap();
    let mut all = Vec::new();
    for seq in seqs {
        for m in one_of_each(seq) {
            w.write(&m, seq * 10).unwrap();
            all.push(m);
        }
        if flush_each {
            w.flush().unwrap();
        }
    }
    w.finish().unwrap();
    all
}

#[test]
fn every_message_reads_back_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let written = write(&path, 1..3, false);
    let log = read_log(&path).unwrap();
    assert!(log.cut_short.is_none());
    let read: Vec<LogMessage> = log.messages.iter().map(|(_, m)| m.clone()).collect();
    assert_eq!(read, written);
    assert_eq!(log.metadata["graph"]["toml"], "[[node]]\nname = \"x\"\n");
    // Display channels were written and decode too: /tf per scan, markers, the grasp pose.
    for topic in [
        "/tf",
        "/vantage/segments/markers",
        "/vantage/belief/markers",
        "/vantage/grasp",
    ] {
        assert_eq!(log.records[topic], 2, "{topic}");
    }
}

#[test]
fn a_file_cut_short_reads_to_its_last_chunk_and_recovers() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let written = write(&path, 1..5, true);
    let whole = std::fs::read(&path).unwrap();
    // Cut in the middle of the last observation's records: as a crash would leave it.
    let cut = dir.path().join("cut.mcap");
    let log_whole = read_log(&path).unwrap();
    let at = whole.len() * 7 / 10;
    std::fs::write(&cut, &whole[..at]).unwrap();
    let log = read_log(&cut).unwrap();
    assert!(log.cut_short.is_some(), "the cut is noticed");
    assert!(!log.messages.is_empty() && log.messages.len() < log_whole.messages.len());
    let read: Vec<LogMessage> = log.messages.iter().map(|(_, m)| m.clone()).collect();
    assert_eq!(
        read[..],
        written[..read.len()],
        "what is read is what was written"
    );

    let fixed = dir.path().join("fixed.mcap");
    let r = recover(&cut, &fixed).unwrap();
    assert!(r.cut_short.is_some());
    assert_eq!(r.metadata, 1);
    let bytes = std::fs::read(&fixed).unwrap();
    assert!(
        mcap::Summary::read(&bytes).unwrap().is_some(),
        "the recovered file has its summary"
    );
    let again = read_log(&fixed).unwrap();
    assert!(again.cut_short.is_none());
    assert_eq!(again.messages, log.messages);
}

#[test]
fn a_record_that_does_not_decode_is_named() {
    let mut a = codec::Assembler::default();
    let e = a.push("/vantage/belief", 1, &[0, 1, 0, 0, 9]).unwrap_err();
    assert!(e.to_string().contains("/vantage/belief"), "{e}");
    // A cloud whose data does not match its width.
    let mut enc = codec::Encoder::default();
    let records = enc.encode(&one_of_each(1)[0]);
    let (topic, mut bytes) = records[0].clone();
    bytes.truncate(bytes.len() - 13);
    assert!(a.push(topic.name, 1, &bytes).is_err());
}

#[test]
fn a_record_declaring_a_huge_length_is_a_cut_not_a_panic() {
    // Found by fuzzing (fuzz/ target mcap): a record length near u64::MAX made the mcap crate
    // overflow an offset.
    let mut bytes = mcap::MAGIC.to_vec();
    bytes.extend_from_slice(&[0x01]);
    bytes.extend_from_slice(&(u64::MAX - 3).to_le_bytes());
    bytes.extend_from_slice(b"rest");
    let log = parse_log(&bytes, std::path::Path::new("x.mcap")).unwrap();
    assert!(log.cut_short.unwrap().contains("declares"));
    // And inside a chunk: a whole log whose first chunk's first record claims too much.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    write(&path, 1..2, true);
    let mut whole = std::fs::read(&path).unwrap();
    // The header record first, then the first chunk.
    let header_len = u64::from_le_bytes(whole[9..17].try_into().unwrap()) as usize;
    let chunk = 8 + 9 + header_len;
    assert_eq!(whole[chunk], 0x06, "a chunk follows the header");
    let compression_len =
        u32::from_le_bytes(whole[chunk + 9 + 28..chunk + 9 + 32].try_into().unwrap());
    let first = chunk + 9 + 32 + compression_len as usize + 8;
    whole[first + 1..first + 9].copy_from_slice(&(u64::MAX - 1).to_le_bytes());
    let log = parse_log(&whole, &path).unwrap();
    assert!(log.cut_short.is_some());
    assert!(log.messages.is_empty());
}

#[test]
fn a_string_declaring_a_huge_length_inside_a_record_is_a_cut_not_an_allocation() {
    // Found by fuzzing: a header record whose profile string claims ~4 GiB.
    let mut bytes = mcap::MAGIC.to_vec();
    bytes.extend_from_slice(&[0x01, 7, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0xfe, 0xff, 0, 0]);
    let log = parse_log(&bytes, std::path::Path::new("x.mcap")).unwrap();
    assert!(log.cut_short.unwrap().contains("corrupt"));
    // What `vantage` writes passes the check whole.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    write(&path, 1..3, true);
    assert!(read_log(&path).unwrap().cut_short.is_none());
}

#[test]
fn every_input_the_fuzzer_broke_the_reader_with_reads_without_harm() {
    // fuzz/artifacts/mcap, each prefixed with the magic as the fuzz target does.
    let found: [&[u8]; 5] = [
        include_bytes!("fuzz_found/crash-fb0465b6d8c6c3256ee41c413bbde090841789b1"),
        include_bytes!("fuzz_found/oom-029a74da2ed4f7fbadfe87861f5de4e66758f7cf"),
        include_bytes!("fuzz_found/oom-c152377ca8215281d8f38d0c2eb18d3b29509b98"),
        // A chunk cut short whose first record is longer than its records section says.
        include_bytes!("fuzz_found/crash-b2d90fc88145bc38591b654d21cb7376e4439d68"),
        // A chunk inside a chunk, the inner one's compression string claiming 4 GiB.
        include_bytes!("fuzz_found/oom-eff82574ef3c57bc3b6e2341094f5448e0f78bc2"),
    ];
    for f in found {
        let mut bytes = mcap::MAGIC.to_vec();
        bytes.extend_from_slice(f);
        let log = parse_log(&bytes, std::path::Path::new("x.mcap")).unwrap();
        assert!(log.cut_short.is_some());
    }
    // The nested chunk is stopped by our check: of the chunk cut short that holds it, only the
    // five empty records before it reach the mcap crate (which allocated 4 GiB for the nested
    // one's header). It starts after the magic, the chunk's record header (9 bytes), its fixed
    // fields (40) and those records (5 × 9).
    let mut bytes = mcap::MAGIC.to_vec();
    bytes.extend_from_slice(found[4]);
    assert_eq!(
        super::file::sane_prefix(&bytes).0,
        mcap::MAGIC.len() + 9 + 40 + 5 * 9,
        "the prefix ends where the nested chunk starts"
    );
    // A chunk index whose map claims 2 bytes: its 10-byte entry is read whole, so the string
    // after it is where the mcap crate looks, and that one claims ~2.5 GiB.
    let mut body = vec![0u8; 32];
    body.extend_from_slice(&2u32.to_le_bytes());
    body.extend_from_slice(&[0u8; 10]);
    body.extend_from_slice(&[0u8; 8]);
    body.extend_from_slice(&0x9797_9797u32.to_le_bytes());
    body.extend_from_slice(&[0u8; 16]);
    let mut bytes = mcap::MAGIC.to_vec();
    bytes.push(0x08);
    bytes.extend_from_slice(&(body.len() as u64).to_le_bytes());
    bytes.extend_from_slice(&body);
    let log = parse_log(&bytes, std::path::Path::new("x.mcap")).unwrap();
    assert!(log.cut_short.unwrap().contains("corrupt"));
}

#[test]
fn a_chunk_cut_short_still_gives_its_whole_records() {
    // One chunk for everything (no flush), cut inside it, as a crash mid-chunk leaves a file.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let written = write(&path, 1..4, false);
    let whole = std::fs::read(&path).unwrap();
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &whole[..whole.len() * 6 / 10]).unwrap();
    let log = read_log(&cut).unwrap();
    assert!(log.cut_short.is_some());
    assert!(!log.messages.is_empty() && log.messages.len() < written.len());
    let read: Vec<LogMessage> = log.messages.iter().map(|(_, m)| m.clone()).collect();
    assert_eq!(read[..], written[..read.len()]);
}
