//! Clouds someone recorded, one view each, in the order they were taken: a PCD or PLY file, a
//! folder of them (in name order), or a ROS 2 bag (one PointCloud2 topic; each cloud's sensor
//! pose from the bag's `/tf` and `/tf_static` when they place its frame).
//!
//! A view's points are in its sensor's frame (a cloud's `frame_id` is taken to be the sensor's
//! own: its origin is where the sensor was). What frame the pipeline runs in is the caller's
//! choice (`vantage run --source`): the bag's tf root, a given camera pose, or the table frame.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context as _, Result};
use cloud::Point;
use nalgebra::Isometry3;
use wire::log::bag::{open_bag, Bag};

/// Where the views come from.
pub enum Recorded {
    Files(Vec<PathBuf>),
    Bag {
        bag: Box<Bag>,
        /// The frame poses are looked up in (`None`: the top of each cloud's tree).
        world_frame: Option<String>,
    },
}

/// One recorded cloud.
pub struct RecordedView {
    /// The file, or the bag's topic and the cloud's number in it.
    pub name: String,
    /// In the sensor's frame, in the recorded order (NaN kept: an organised cloud stays so).
    pub points: Vec<Point>,
    pub width: usize,
    pub height: usize,
    /// Sensor frame → the world frame the bag's /tf places it in, and that frame's name; `None`
    /// for a file, or a cloud whose frame /tf does not know.
    pub pose: Option<(String, Isometry3<f32>)>,
    /// Why a bag's cloud has no pose although its /tf has transforms.
    pub no_pose: Option<String>,
}

fn is_bag(path: &Path) -> bool {
    if path.is_dir() {
        // A rosbag2 folder: its metadata and MCAP files.
        return path.join("metadata.yaml").exists();
    }
    path.extension().is_some_and(|e| e == "mcap")
}

impl Recorded {
    /// A PCD or PLY file, a folder of them, an MCAP bag or a rosbag2 folder; `topic` names the
    /// bag's cloud topic (needed only when it has several) and `world_frame` the frame of its
    /// /tf that poses are wanted in.
    pub fn open(path: &Path, topic: Option<&str>, world_frame: Option<&str>) -> Result<Self> {
        if !path.exists() {
            bail!("{}: no such file or folder", path.display());
        }
        if is_bag(path) {
            let bag = open_bag(path, topic)?;
            if let Some(why) = &bag.cut_short {
                eprintln!("{}: read up to the damage: {why}", path.display());
            }
            return Ok(Recorded::Bag {
                bag: Box::new(bag),
                world_frame: world_frame.map(str::to_string),
            });
        }
        if topic.is_some() || world_frame.is_some() {
            bail!(
                "{}: --topic and --world-frame are for a ROS 2 bag (.mcap or a rosbag2 folder)",
                path.display()
            );
        }
        if !path.is_dir() {
            return Ok(Recorded::Files(vec![path.into()]));
        }
        let mut files: Vec<PathBuf> = std::fs::read_dir(path)
            .with_context(|| format!("reading {}", path.display()))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| {
                p.extension().and_then(|e| e.to_str()).is_some_and(|e| {
                    cloud::io::CLOUD_EXTENSIONS.contains(&e.to_ascii_lowercase().as_str())
                })
            })
            .collect();
        files.sort();
        if files.is_empty() {
            bail!(
                "{}: a folder with no .pcd or .ply file (nor a rosbag2 folder: no metadata.yaml)",
                path.display()
            );
        }
        Ok(Recorded::Files(files))
    }

    /// How many views there are.
    pub fn len(&self) -> usize {
        match self {
            Recorded::Files(f) => f.len(),
            Recorded::Bag { bag, .. } => bag.clouds.len(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// What it is, for a person: "3 PCD/PLY files" or "12 clouds of /camera/points in BAG".
    pub fn describe(&self) -> String {
        match self {
            Recorded::Files(f) if f.len() == 1 => f[0].display().to_string(),
            Recorded::Files(f) => format!("{} cloud files", f.len()),
            Recorded::Bag { bag, .. } => format!(
                "{} clouds of {} in {}",
                bag.clouds.len(),
                bag.cloud_topic,
                bag.files
                    .first()
                    .map(|f| f.display().to_string())
                    .unwrap_or_default()
            ),
        }
    }

    /// View `i` (from 0), read or decoded now; an error names the file or the message.
    pub fn view(&self, i: usize) -> Result<RecordedView> {
        match self {
            Recorded::Files(files) => {
                let path = files.get(i).context("no such view")?;
                let data = cloud::io::read_cloud(path)?;
                Ok(RecordedView {
                    name: path.display().to_string(),
                    width: data.width,
                    height: data.height,
                    points: data.points,
                    pose: None,
                    no_pose: None,
                })
            }
            Recorded::Bag { bag, world_frame } => {
                let c = bag.clouds.get(i).context("no such view")?;
                let name = format!(
                    "{} cloud {} (stamp {} ns)",
                    bag.cloud_topic,
                    i + 1,
                    c.stamp_ns
                );
                let points = c
                    .message
                    .xyz()
                    .map_err(|e| anyhow::anyhow!("{name}: {e}"))?;
                let (pose, no_pose) =
                    match bag.tf.lookup(c.frame(), world_frame.as_deref(), c.stamp_ns) {
                        // A frame that is its own root: /tf does not place it anywhere.
                        Ok((root, _)) if root == c.frame() && world_frame.is_none() => (None, None),
                        Ok((root, iso)) => (Some((root, iso.cast::<f32>())), None),
                        Err(e) if bag.tf.knows(c.frame()) || world_frame.is_some() => {
                            (None, Some(e.to_string()))
                        }
                        Err(_) => (None, None),
                    };
                Ok(RecordedView {
                    name,
                    width: c.message.width as usize,
                    height: c.message.height as usize,
                    points,
                    pose,
                    no_pose,
                })
            }
        }
    }
}
