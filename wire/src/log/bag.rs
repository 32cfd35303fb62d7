//! A ROS 2 bag someone else recorded — one MCAP file, or a rosbag2 folder of them (with its
//! `metadata.yaml`) — read for its clouds: the messages of one `sensor_msgs/PointCloud2`
//! topic, and `/tf` and `/tf_static` as a [`TfTree`].
//!
//! The bag is read at open; only the chosen topic's clouds are kept (as decoded messages, about
//! their size in the bag), and each file is read into memory while it is read (without
//! `--topic`, twice: once to list the topics, once for the clouds). Chunks may be uncompressed or zstd (what
//! `ros2 bag record -s mcap` and rosbags write); lz4 chunks are refused with the reason. Every
//! length is checked before the mcap crate parses a record (as for our own logs), a zstd
//! chunk's records after it is opened.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use mcap::records::Record;

use super::ros::{self, PointCloud2, TfMessage};
use super::tf::TfTree;

/// What is wrong with a bag, naming the file.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {what}")]
pub struct BagError {
    pub path: PathBuf,
    pub what: String,
}

fn bag_error(path: &Path, what: impl Into<String>) -> BagError {
    BagError {
        path: path.into(),
        what: what.into(),
    }
}

/// A topic of the bag.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct TopicInfo {
    /// The schema's name as written (`sensor_msgs/msg/PointCloud2`).
    pub schema: String,
    /// The message encoding (`cdr` for ROS 2).
    pub encoding: String,
    pub messages: usize,
}

/// One cloud of the bag, as recorded.
#[derive(Clone, Debug)]
pub struct BagCloud {
    /// When the recorder received it (ns).
    pub log_time_ns: u64,
    /// Its header's stamp (ns): when the sensor took it, the time /tf is looked up at.
    pub stamp_ns: u64,
    pub message: PointCloud2,
}

impl BagCloud {
    /// Its frame (`header.frame_id`, a leading slash dropped as tf2 does).
    pub fn frame(&self) -> &str {
        self.message.header.frame_id.trim_start_matches('/')
    }
}

/// The clouds of one topic and the transform tree.
#[derive(Clone, Debug)]
pub struct Bag {
    /// The MCAP files read, in order.
    pub files: Vec<PathBuf>,
    pub topics: BTreeMap<String, TopicInfo>,
    pub cloud_topic: String,
    /// In the order they were recorded.
    pub clouds: Vec<BagCloud>,
    pub tf: TfTree,
    /// Records that were dropped, each with the reason (a transform that does not decode, …).
    pub dropped: Vec<String>,
    /// Why reading stopped before the end of a file cut short.
    pub cut_short: Option<String>,
}

/// Whether a schema name is this ROS 2 type, written `pkg/msg/Type` or `pkg/Type`.
fn is_type(schema: &str, pkg: &str, ty: &str) -> bool {
    schema == format!("{pkg}/msg/{ty}") || schema == format!("{pkg}/{ty}")
}

/// The MCAP files of a bag: the file itself, or a rosbag2 folder's `*.mcap` in the order of
/// their split number (`bag_0.mcap`, `bag_1.mcap`, … `bag_10.mcap`).
pub fn bag_files(path: &Path) -> Result<Vec<PathBuf>, BagError> {
    if !path.is_dir() {
        return Ok(vec![path.into()]);
    }
    let entries = std::fs::read_dir(path).map_err(|e| bag_error(path, e.to_string()))?;
    let mut files: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "mcap"))
        .collect();
    let split = |p: &PathBuf| -> (u64, String) {
        let stem = p.file_stem().and_then(|s| s.to_str()).unwrap_or("");
        let n = stem.rsplit('_').next().and_then(|n| n.parse().ok());
        (n.unwrap_or(u64::MAX), stem.to_string())
    };
    files.sort_by_key(split);
    if files.is_empty() {
        return Err(bag_error(
            path,
            "a folder with no .mcap file (a rosbag2 folder holds metadata.yaml and NAME_0.mcap)",
        ));
    }
    Ok(files)
}

/// Reads a bag for the clouds of `topic`, or of its only PointCloud2 topic when `None`.
pub fn open_bag(path: &Path, topic: Option<&str>) -> Result<Bag, BagError> {
    let files = bag_files(path)?;
    bag_of(path, files, topic, &|file, topic, keep, bag, clouds| {
        read_file(file, topic, keep, bag, clouds)
    })
}

/// A bag of one MCAP file's bytes already in memory (what the fuzz target reads).
pub fn parse_bag(bytes: &[u8], topic: Option<&str>) -> Result<Bag, BagError> {
    let name = Path::new("in memory");
    bag_of(
        name,
        vec![name.into()],
        topic,
        &|file, topic, keep, bag, clouds| read_bytes(file, bytes, topic, keep, bag, clouds),
    )
}

/// Reads one file of a bag into it, keeping what `Keep` says.
type ReadOne<'a> = dyn Fn(
        &Path,
        Option<&str>,
        Keep,
        &mut Bag,
        &mut BTreeMap<String, Vec<BagCloud>>,
    ) -> Result<(), BagError>
    + 'a;

fn bag_of(
    path: &Path,
    files: Vec<PathBuf>,
    topic: Option<&str>,
    read_file: &ReadOne<'_>,
) -> Result<Bag, BagError> {
    let mut bag = Bag {
        files: files.clone(),
        topics: BTreeMap::new(),
        cloud_topic: String::new(),
        clouds: Vec::new(),
        tf: TfTree::default(),
        dropped: Vec::new(),
        cut_short: None,
    };
    // Without a topic named, a first pass lists the topics (and reads /tf) keeping no cloud, so
    // that only the chosen topic's clouds are ever held; the second pass keeps those.
    let mut clouds: BTreeMap<String, Vec<BagCloud>> = BTreeMap::new();
    let first = if topic.is_none() {
        Keep::Nothing
    } else {
        Keep::Everything
    };
    for file in &files {
        read_file(file, topic, first, &mut bag, &mut clouds)?;
    }
    let cloud_topics: Vec<&String> = bag
        .topics
        .iter()
        .filter(|(_, t)| is_type(&t.schema, "sensor_msgs", "PointCloud2"))
        .map(|(name, _)| name)
        .collect();
    let chosen = match topic {
        Some(t) => {
            let info = bag.topics.get(t).ok_or_else(|| {
                bag_error(
                    path,
                    format!(
                        "no topic {t}; its PointCloud2 topics: {}",
                        list(&cloud_topics)
                    ),
                )
            })?;
            if !is_type(&info.schema, "sensor_msgs", "PointCloud2") {
                return Err(bag_error(
                    path,
                    format!(
                        "topic {t} carries {}, not sensor_msgs/msg/PointCloud2",
                        info.schema
                    ),
                ));
            }
            t.to_string()
        }
        None => match cloud_topics.as_slice() {
            [one] => one.to_string(),
            [] => {
                return Err(bag_error(
                    path,
                    format!(
                        "no sensor_msgs/msg/PointCloud2 topic (topics: {})",
                        list(&bag.topics.keys().collect::<Vec<_>>())
                    ),
                ))
            }
            several => {
                return Err(bag_error(
                    path,
                    format!(
                        "{} PointCloud2 topics ({}): name one with --topic",
                        several.len(),
                        list(several)
                    ),
                ))
            }
        },
    };
    if topic.is_none() {
        // The second pass: the chosen topic's clouds (the transforms are already in).
        for file in &files {
            read_file(file, Some(&chosen), Keep::Clouds, &mut bag, &mut clouds)?;
        }
    }
    let mut chosen_clouds = clouds.remove(&chosen).unwrap_or_default();
    chosen_clouds.sort_by_key(|c| c.log_time_ns);
    if chosen_clouds.is_empty() {
        return Err(bag_error(
            path,
            format!("topic {chosen} has no message that decodes"),
        ));
    }
    bag.cloud_topic = chosen;
    bag.clouds = chosen_clouds;
    Ok(bag)
}

fn list<S: AsRef<str>>(names: &[S]) -> String {
    if names.is_empty() {
        return "none".into();
    }
    names
        .iter()
        .map(|n| n.as_ref())
        .collect::<Vec<_>>()
        .join(", ")
}

/// What a pass over a file keeps.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Keep {
    /// Topics and transforms only.
    Nothing,
    /// The clouds of the topic asked for only (topics and transforms were read before).
    Clouds,
    /// Topics, transforms and the clouds of the topic asked for.
    Everything,
}

fn read_file(
    file: &Path,
    topic: Option<&str>,
    keep: Keep,
    bag: &mut Bag,
    clouds: &mut BTreeMap<String, Vec<BagCloud>>,
) -> Result<(), BagError> {
    let bytes = std::fs::read(file).map_err(|e| bag_error(file, e.to_string()))?;
    read_bytes(file, &bytes, topic, keep, bag, clouds)
}

/// One MCAP file's bytes (`file` names it in errors) into the bag.
fn read_bytes(
    file: &Path,
    bytes: &[u8],
    topic: Option<&str>,
    keep: Keep,
    bag: &mut Bag,
    clouds: &mut BTreeMap<String, Vec<BagCloud>>,
) -> Result<(), BagError> {
    if !super::file::is_mcap(bytes) {
        return Err(bag_error(
            file,
            "not an MCAP file (a ROS 2 bag in the sqlite3 format can be turned into one with \
             `ros2 bag convert` or rosbags-convert)",
        ));
    }
    // Channel id → topic; schema id → name.
    let mut schemas: BTreeMap<u16, String> = BTreeMap::new();
    let mut channels: BTreeMap<u16, String> = BTreeMap::new();
    let cut = each_record(bytes, &mut |record| match record {
        Record::Schema { header, .. } => {
            schemas.insert(header.id, header.name);
        }
        Record::Channel(c) => {
            let schema = schemas.get(&c.schema_id).cloned().unwrap_or_default();
            bag.topics.entry(c.topic.clone()).or_insert(TopicInfo {
                schema,
                encoding: c.message_encoding,
                messages: 0,
            });
            channels.insert(c.id, c.topic);
        }
        // The second pass: only the clouds (topics were counted, transforms taken, before).
        Record::Message { header, data } if keep == Keep::Clouds => {
            // Others are passed over here, not counted again below.
            let ours = channels.get(&header.channel_id).map(String::as_str) == topic;
            if ours {
                take_cloud(
                    topic.unwrap_or_default(),
                    &data,
                    header.log_time,
                    bag,
                    clouds,
                );
            }
        }
        Record::Message { header, data } => {
            let Some(name) = channels.get(&header.channel_id) else {
                bag.dropped.push(format!(
                    "a message on channel {} that no channel record names",
                    header.channel_id
                ));
                return;
            };
            let info = bag.topics.get_mut(name).expect("every channel is a topic");
            info.messages += 1;
            if info.encoding != "cdr" {
                return;
            }
            let is_tf = name == "/tf" || name == "/tf_static";
            if is_tf && is_type(&info.schema, "tf2_msgs", "TFMessage") {
                take_tf(name, &data, header.log_time, bag);
            } else if keep == Keep::Everything
                && is_type(&info.schema, "sensor_msgs", "PointCloud2")
                && topic == Some(name.as_str())
            {
                let name = name.clone();
                take_cloud(&name, &data, header.log_time, bag, clouds);
            }
        }
        _ => {}
    })
    .map_err(|what| bag_error(file, what))?;
    if cut.is_some() {
        bag.cut_short = cut;
    }
    Ok(())
}

/// The most a chunk may hold uncompressed (its header says how much; a corrupt one could ask
/// for anything). Recorders write chunks of a few MB; a single 4K depth cloud is ~30 MB.
const MAX_CHUNK_BYTES: u64 = 1 << 30;

/// Every record of an MCAP file, in order, chunks opened (uncompressed or zstd), every length
/// checked before the mcap crate parses a record. Returns why reading stopped early for a file
/// cut short or damaged part way (what was before it is read); an error for a chunk that
/// cannot be opened at all.
fn each_record(bytes: &[u8], f: &mut dyn FnMut(Record<'_>)) -> Result<Option<String>, String> {
    let (sane, mut why) = super::file::sane_prefix(bytes);
    let records_of = |b: &[u8], f: &mut dyn FnMut(Record<'_>)| -> Result<(), String> {
        let mut at = 0;
        while at + 9 <= b.len() {
            let Some(body) = record_body(b, at) else {
                return Err(format!("a record at byte {at} runs past its chunk"));
            };
            match mcap::read::parse_record(b[at], body) {
                Ok(r) => f(r),
                Err(e) => return Err(format!("a record at byte {at}: {e}")),
            }
            at += 9 + body.len();
        }
        Ok(())
    };
    let top = &bytes[mcap::MAGIC.len().min(sane)..sane];
    let mut at = 0;
    while at + 9 <= top.len() {
        let op = top[at];
        // The end of a chunk cut short (a recorder that died): its whole records are lost.
        let Some(body) = record_body(top, at) else {
            why.get_or_insert_with(|| format!("byte {at}: a chunk cut short"));
            break;
        };
        at += 9 + body.len();
        if op != 0x06 {
            match mcap::read::parse_record(op, body) {
                Ok(r) => f(r),
                Err(e) => {
                    why.get_or_insert(e.to_string());
                    break;
                }
            }
            continue;
        }
        let (header, data) = match mcap::read::parse_record(op, body) {
            Ok(Record::Chunk { header, data }) => (header, data),
            Ok(_) => unreachable!("opcode 0x06 is a chunk"),
            Err(e) => {
                why.get_or_insert(e.to_string());
                break;
            }
        };
        let opened;
        let records: &[u8] = match header.compression.as_str() {
            "" => &data,
            "zstd" => {
                if header.uncompressed_size > MAX_CHUNK_BYTES {
                    return Err(format!(
                        "a chunk says it holds {} bytes uncompressed (at most {MAX_CHUNK_BYTES})",
                        header.uncompressed_size
                    ));
                }
                opened = unzstd(&data, header.uncompressed_size)?;
                super::file::records_fit(&opened, 0).map_err(|e| format!("a zstd chunk: {e}"))?;
                &opened
            }
            other => {
                return Err(format!(
                    "its chunks are compressed with {other}, which this build does not read \
                     (it reads uncompressed and zstd chunks)"
                ))
            }
        };
        records_of(records, f)?;
    }
    Ok(why)
}

/// The body of the record at `at` (opcode, u64 length, body), if it is all there.
fn record_body(b: &[u8], at: usize) -> Option<&[u8]> {
    let len = u64::from_le_bytes(b.get(at + 1..at + 9)?.try_into().ok()?);
    b.get(at + 9..(at + 9).checked_add(usize::try_from(len).ok()?)?)
}

/// A zstd chunk's records, which must come to exactly `size` bytes.
fn unzstd(data: &[u8], size: u64) -> Result<Vec<u8>, String> {
    use std::io::Read;
    let decoder =
        ruzstd::decoding::StreamingDecoder::new(data).map_err(|e| format!("a zstd chunk: {e}"))?;
    let mut out = Vec::with_capacity(size.min(1 << 26) as usize);
    decoder
        .take(size + 1)
        .read_to_end(&mut out)
        .map_err(|e| format!("a zstd chunk: {e}"))?;
    if out.len() as u64 != size {
        return Err(format!(
            "a zstd chunk holds {} bytes, its header says {size}",
            out.len()
        ));
    }
    Ok(out)
}

fn take_cloud(
    topic: &str,
    data: &[u8],
    log_time: u64,
    bag: &mut Bag,
    clouds: &mut BTreeMap<String, Vec<BagCloud>>,
) {
    match ros::decode::<PointCloud2>(data) {
        Ok(message) => clouds.entry(topic.to_string()).or_default().push(BagCloud {
            log_time_ns: log_time,
            stamp_ns: message.header.stamp.ns(),
            message,
        }),
        Err(e) => bag.dropped.push(format!(
            "{topic} at log time {log_time} ns: not a PointCloud2 ({e})"
        )),
    }
}

fn take_tf(topic: &str, data: &[u8], log_time: u64, bag: &mut Bag) {
    match ros::decode::<TfMessage>(data) {
        Ok(m) => {
            for t in &m.transforms {
                if let Err(e) = bag.tf.insert(t, topic == "/tf_static") {
                    bag.dropped
                        .push(format!("{topic} at log time {log_time} ns: {e}"));
                }
            }
        }
        Err(e) => bag.dropped.push(format!(
            "{topic} at log time {log_time} ns: not a TFMessage ({e})"
        )),
    }
}

/// A bag written as a ROS 2 recorder writes one (profile `ros2`, schemas `pkg/msg/Type`, CDR
/// messages, no compression): what `ros2source --probe` keeps of the first cloud it took off
/// the network with the transforms it heard, so that `vantage run` plans a live run as it
/// plans one on a bag.
pub struct BagWriter {
    path: PathBuf,
    writer: mcap::Writer<std::io::BufWriter<std::fs::File>>,
    schemas: BTreeMap<String, u16>,
    channels: BTreeMap<String, u16>,
}

impl BagWriter {
    pub fn create(path: &Path) -> Result<Self, BagError> {
        let file = std::fs::File::create(path).map_err(|e| bag_error(path, e.to_string()))?;
        let writer = mcap::WriteOptions::new()
            .profile("ros2")
            .compression(None)
            .create(std::io::BufWriter::new(file))
            .map_err(|e| bag_error(path, e.to_string()))?;
        Ok(Self {
            path: path.into(),
            writer,
            schemas: BTreeMap::new(),
            channels: BTreeMap::new(),
        })
    }

    /// One message: its topic, its type (`pkg/Type`), when it was received, its CDR (with
    /// the encapsulation header).
    pub fn write(
        &mut self,
        topic: &str,
        ty: &str,
        log_time_ns: u64,
        cdr: &[u8],
    ) -> Result<(), BagError> {
        let fail = |e: mcap::McapError| bag_error(&self.path, e.to_string());
        let schema = match self.schemas.get(ty) {
            Some(&id) => id,
            None => {
                let id = (self.writer)
                    .add_schema(&ros::schema_name(ty), "ros2msg", ros::schema(ty).as_bytes())
                    .map_err(fail)?;
                self.schemas.insert(ty.into(), id);
                id
            }
        };
        let channel = match self.channels.get(topic) {
            Some(&id) => id,
            None => {
                let id = (self.writer)
                    .add_channel(schema, topic, "cdr", &BTreeMap::new())
                    .map_err(fail)?;
                self.channels.insert(topic.into(), id);
                id
            }
        };
        (self.writer)
            .write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: channel,
                    sequence: 0,
                    log_time: log_time_ns,
                    publish_time: log_time_ns,
                },
                cdr,
            )
            .map_err(fail)
    }

    pub fn finish(mut self) -> Result<(), BagError> {
        let fail = |e: mcap::McapError| bag_error(&self.path, e.to_string());
        self.writer.finish().map_err(fail)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::log::ros::{Header, PointField, Pose, Quaternion, Time, TransformStamped, Vec3};

    fn cloud(t_ns: u64, frame: &str, pts: &[[f32; 3]]) -> PointCloud2 {
        let field = |name: &str, offset| PointField {
            name: name.into(),
            offset,
            datatype: ros::FLOAT32,
            count: 1,
        };
        PointCloud2 {
            header: Header {
                stamp: Time::from_ns(t_ns),
                frame_id: frame.into(),
            },
            height: 1,
            width: pts.len() as u32,
            fields: vec![field("x", 0), field("y", 4), field("z", 8)],
            point_step: 16,
            row_step: 16 * pts.len() as u32,
            data: pts
                .iter()
                .flat_map(|p| p.iter().flat_map(|v| v.to_le_bytes()).chain([0; 4]))
                .collect(),
            ..Default::default()
        }
    }

    fn up(parent: &str, child: &str, t_ns: u64, z: f64) -> TfMessage {
        TfMessage {
            transforms: vec![TransformStamped {
                header: Header {
                    stamp: Time::from_ns(t_ns),
                    frame_id: parent.into(),
                },
                child_frame_id: child.into(),
                transform: Pose {
                    position: Vec3 { x: 0.0, y: 0.0, z },
                    orientation: Quaternion {
                        w: 1.0,
                        ..Default::default()
                    },
                },
            }],
        }
    }

    /// A bag as a ROS 2 recorder writes one: schemas `pkg/msg/Type`, channels, messages.
    fn write_bag(path: &Path, extra_cloud_topic: bool) {
        const PC: &str = "sensor_msgs/PointCloud2";
        const TF: &str = "tf2_msgs/TFMessage";
        let mut w = BagWriter::create(path).unwrap();
        let mut put = |topic: &str, ty: &str, t: u64, data: Vec<u8>| {
            w.write(topic, ty, t, &data).unwrap();
        };
        put(
            "/tf_static",
            TF,
            0,
            ros::encode(&up("base", "camera", 0, 1.0)),
        );
        put("/tf", TF, 0, ros::encode(&up("odom", "base", 0, 0.0)));
        put(
            "/tf",
            TF,
            2_000,
            ros::encode(&up("odom", "base", 2_000, 0.5)),
        );
        let cloud_at = |t, frame, pts: &[[f32; 3]]| ros::encode(&cloud(t, frame, pts));
        put(
            "/camera/points",
            PC,
            1_000,
            cloud_at(1_000, "/camera", &[[1.0, 2.0, 3.0]]),
        );
        put(
            "/camera/points",
            PC,
            3_000,
            cloud_at(3_000, "camera", &[[0.0; 3]; 2]),
        );
        put(
            "/camera/points",
            PC,
            4_000,
            b"\x00\x01\x00\x00garbage".to_vec(),
        );
        put("/tf", TF, 4_000, b"\x00\x01\x00\x00".to_vec());
        if extra_cloud_topic {
            put(
                "/other/points",
                PC,
                5_000,
                cloud_at(5_000, "camera", &[[0.0; 3]]),
            );
        }
        w.finish().unwrap();
    }

    #[test]
    fn a_recorded_bag_gives_its_clouds_and_their_poses() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("bag_0.mcap");
        write_bag(&path, false);
        // The file, and the rosbag2 folder holding it.
        for at in [path.as_path(), dir.path()] {
            let bag = open_bag(at, None).unwrap();
            assert_eq!(bag.cloud_topic, "/camera/points");
            assert_eq!(bag.clouds.len(), 2);
            assert_eq!(bag.dropped.len(), 2, "{:?}", bag.dropped);
            let c = &bag.clouds[0];
            assert_eq!((c.frame(), c.stamp_ns), ("camera", 1_000));
            assert_eq!(
                c.message.xyz().unwrap()[0],
                cloud::Point::new(1.0, 2.0, 3.0)
            );
            // Half way between the two samples of odom → base, then 1 m up to the camera.
            let (root, pose) = bag.tf.lookup(c.frame(), None, c.stamp_ns).unwrap();
            assert_eq!(root, "odom");
            assert!((pose.translation.vector.z - 1.25).abs() < 1e-9);
        }
    }

    #[test]
    fn a_bag_that_cannot_be_used_says_why() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("two.mcap");
        write_bag(&path, true);
        let e = open_bag(&path, None).unwrap_err().to_string();
        assert!(
            e.contains("2 PointCloud2 topics") && e.contains("--topic"),
            "{e}"
        );
        assert_eq!(
            open_bag(&path, Some("/other/points")).unwrap().clouds.len(),
            1
        );
        let e = open_bag(&path, Some("/tf")).unwrap_err().to_string();
        assert!(e.contains("not sensor_msgs/msg/PointCloud2"), "{e}");
        let e = open_bag(&path, Some("/nope")).unwrap_err().to_string();
        assert!(e.contains("/camera/points, /other/points"), "{e}");
        let not = dir.path().join("x.mcap");
        std::fs::write(&not, b"SQLite format 3\0").unwrap();
        let e = open_bag(&not, None).unwrap_err().to_string();
        assert!(e.contains("not an MCAP file"), "{e}");
        let empty = tempfile::tempdir().unwrap();
        let e = open_bag(empty.path(), None).unwrap_err().to_string();
        assert!(e.contains("no .mcap file"), "{e}");
    }

    /// A bag cut anywhere or with a byte flipped anywhere reads what it can or says why; it
    /// never panics.
    #[test]
    fn a_damaged_bag_is_an_error_or_a_shorter_bag_never_a_panic() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("bag.mcap");
        write_bag(&path, false);
        let whole = std::fs::read(&path).unwrap();
        let damaged = dir.path().join("damaged.mcap");
        for cut in (0..whole.len()).step_by(7) {
            std::fs::write(&damaged, &whole[..cut]).unwrap();
            let _ = open_bag(&damaged, None);
            let mut flipped = whole.clone();
            flipped[cut] ^= 0xff;
            std::fs::write(&damaged, &flipped).unwrap();
            let _ = open_bag(&damaged, None);
        }
    }

    /// The same bag with every chunk's records zstd-compressed, as a ROS 2 recorder writes them
    /// (the summary's offsets are left stale: this reader does not use them).
    fn zstd_of(whole: &[u8]) -> Vec<u8> {
        let u64_at = |b: &[u8], at: usize| u64::from_le_bytes(b[at..at + 8].try_into().unwrap());
        let mut out = mcap::MAGIC.to_vec();
        let mut at = mcap::MAGIC.len();
        while at + 9 <= whole.len() {
            let (op, len) = (whole[at], u64_at(whole, at + 1) as usize);
            let body = &whole[at + 9..at + 9 + len];
            at += 9 + len;
            if op != 0x06 {
                out.push(op);
                out.extend_from_slice(&(len as u64).to_le_bytes());
                out.extend_from_slice(body);
                continue;
            }
            // start, end, uncompressed size, crc, compression (empty), records length, records.
            let name_len = u32::from_le_bytes(body[28..32].try_into().unwrap()) as usize;
            assert_eq!(name_len, 0);
            let records = &body[40..];
            let packed = ruzstd::encoding::compress_to_vec(
                records,
                ruzstd::encoding::CompressionLevel::Fastest,
            );
            let mut chunk = body[..24].to_vec();
            chunk.extend_from_slice(&0u32.to_le_bytes());
            chunk.extend_from_slice(&4u32.to_le_bytes());
            chunk.extend_from_slice(b"zstd");
            chunk.extend_from_slice(&(packed.len() as u64).to_le_bytes());
            chunk.extend_from_slice(&packed);
            out.push(0x06);
            out.extend_from_slice(&(chunk.len() as u64).to_le_bytes());
            out.extend_from_slice(&chunk);
        }
        out.extend_from_slice(&whole[at..]);
        out
    }

    #[test]
    fn a_zstd_bag_reads_as_the_plain_one_and_damage_never_panics() {
        let dir = tempfile::tempdir().unwrap();
        let plain = dir.path().join("plain.mcap");
        write_bag(&plain, false);
        let whole = std::fs::read(&plain).unwrap();
        let packed = zstd_of(&whole);
        assert!(packed.windows(4).any(|w| w == b"zstd"));
        let zstd = dir.path().join("zstd.mcap");
        std::fs::write(&zstd, &packed).unwrap();
        let (a, b) = (
            open_bag(&plain, None).unwrap(),
            open_bag(&zstd, None).unwrap(),
        );
        assert_eq!(a.clouds.len(), b.clouds.len());
        for (x, y) in a.clouds.iter().zip(&b.clouds) {
            assert_eq!(x.message, y.message);
        }
        let damaged = dir.path().join("damaged.mcap");
        for cut in (0..packed.len()).step_by(5) {
            std::fs::write(&damaged, &packed[..cut]).unwrap();
            let _ = open_bag(&damaged, None);
            let mut flipped = packed.clone();
            flipped[cut] ^= 0xff;
            std::fs::write(&damaged, &flipped).unwrap();
            let _ = open_bag(&damaged, None);
        }
    }
}
