//! The transform tree of a recorded run's `/tf` and `/tf_static`: where a frame was, in its
//! tree's root (or an ancestor named), at a given time — tf2's lookup, for a bag read whole.
//!
//! Between two samples of an edge the transform is interpolated (linear in position, slerp in
//! rotation) as tf2 does; before the first or after the last sample the nearest one is used
//! if it is at most [`TfTree::max_gap_ns`] away (tf2 would refuse to extrapolate at all, but a
//! camera's cloud often comes a few milliseconds after the last /tf of a still robot).

use std::collections::BTreeMap;

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};

use super::ros::TransformStamped;

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TfError {
    #[error("frame `{0}` is in neither /tf nor /tf_static")]
    Unknown(String),
    #[error(
        "no transform `{parent}` → `{child}` within {gap_s:.2} s of {t_s:.3} s (its samples span \
         {first_s:.3} … {last_s:.3} s)"
    )]
    NoSampleNear {
        parent: String,
        child: String,
        t_s: f64,
        gap_s: f64,
        first_s: f64,
        last_s: f64,
    },
    #[error("`{root}` is not above `{frame}` in /tf (the top of its tree is `{top}`)")]
    NotAbove {
        root: String,
        frame: String,
        top: String,
    },
    #[error("the /tf tree has a cycle through `{0}`")]
    Cycle(String),
}

/// One parent → child edge and its samples in time order.
#[derive(Clone, Debug)]
struct Edge {
    parent: String,
    is_static: bool,
    samples: Vec<(u64, Isometry3<f64>)>,
}

/// Every edge of `/tf` and `/tf_static`, by child frame (a frame has one parent, as in tf2: a
/// new parent replaces the old one).
#[derive(Clone, Debug)]
pub struct TfTree {
    edges: BTreeMap<String, Edge>,
    /// How far from its nearest sample a dynamic edge may be looked up outside its samples.
    pub max_gap_ns: u64,
}

impl Default for TfTree {
    fn default() -> Self {
        Self {
            edges: BTreeMap::new(),
            max_gap_ns: 500_000_000,
        }
    }
}

/// ROS 1 bags and some drivers write frame ids with a leading slash; tf2 ignores it.
fn frame_name(name: &str) -> &str {
    name.trim_start_matches('/')
}

impl TfTree {
    /// Takes one transform of `/tf` (`is_static` false) or `/tf_static`. A transform that is no
    /// rigid motion (non-finite, a zero quaternion) or names no frame is refused with the reason.
    pub fn insert(&mut self, t: &TransformStamped, is_static: bool) -> Result<(), String> {
        let (parent, child) = (
            frame_name(&t.header.frame_id),
            frame_name(&t.child_frame_id),
        );
        if parent.is_empty() || child.is_empty() || parent == child {
            return Err(format!(
                "a transform `{}` → `{}` names no two frames",
                t.header.frame_id, t.child_frame_id
            ));
        }
        let (p, q) = (t.transform.position, t.transform.orientation);
        let q = Quaternion::new(q.w, q.x, q.y, q.z);
        let values = [p.x, p.y, p.z, q.w, q.i, q.j, q.k];
        if values.iter().any(|v| !v.is_finite()) || q.norm() < 1e-9 {
            return Err(format!(
                "the transform `{parent}` → `{child}` is not a rigid motion (non-finite, or a zero quaternion)"
            ));
        }
        let iso = Isometry3::from_parts(
            Translation3::new(p.x, p.y, p.z),
            UnitQuaternion::from_quaternion(q),
        );
        let edge = self.edges.entry(child.to_string()).or_insert_with(|| Edge {
            parent: parent.to_string(),
            is_static,
            samples: Vec::new(),
        });
        if edge.parent != parent || edge.is_static != is_static {
            *edge = Edge {
                parent: parent.to_string(),
                is_static,
                samples: Vec::new(),
            };
        }
        let stamp = t.header.stamp.ns();
        // Samples come nearly in order; keep them sorted (one at an equal stamp replaces it).
        match edge.samples.binary_search_by_key(&stamp, |(s, _)| *s) {
            Ok(i) => edge.samples[i].1 = iso,
            Err(i) => edge.samples.insert(i, (stamp, iso)),
        }
        Ok(())
    }

    /// Forgets the samples of each dynamic edge more than `window_ns` older than its newest
    /// (keeping two at least, to interpolate between), and all but the newest of a static one:
    /// a tree fed by a live `/tf` for hours stays the size of its window, as tf2's buffer
    /// (10 s by default) does.
    pub fn forget_older_than(&mut self, window_ns: u64) {
        for e in self.edges.values_mut() {
            let Some(&(newest, _)) = e.samples.last() else {
                continue;
            };
            let keep = if e.is_static { 1 } else { 2 };
            let old = e
                .samples
                .partition_point(|(t, _)| t.saturating_add(window_ns) < newest);
            let cut = if e.is_static { e.samples.len() } else { old };
            e.samples
                .drain(..cut.min(e.samples.len().saturating_sub(keep)));
        }
    }

    /// Whether the tree names this frame (as a child or a parent).
    pub fn knows(&self, frame: &str) -> bool {
        let frame = frame_name(frame);
        self.edges.contains_key(frame) || self.edges.values().any(|e| e.parent == frame)
    }

    /// The pose of `frame` in `root` (when `None`, the top of `frame`'s tree) at `t_ns`, and the
    /// root's name. A frame is its own root when nothing is above it.
    pub fn lookup(
        &self,
        frame: &str,
        root: Option<&str>,
        t_ns: u64,
    ) -> Result<(String, Isometry3<f64>), TfError> {
        let frame = frame_name(frame);
        let root = root.map(frame_name);
        if !self.knows(frame) {
            return Err(TfError::Unknown(frame.into()));
        }
        let mut pose = Isometry3::identity();
        let mut at = frame;
        for _ in 0..=self.edges.len() {
            if Some(at) == root {
                return Ok((at.to_string(), pose));
            }
            let Some(edge) = self.edges.get(at) else {
                return match root {
                    Some(r) => Err(TfError::NotAbove {
                        root: r.into(),
                        frame: frame.into(),
                        top: at.into(),
                    }),
                    None => Ok((at.to_string(), pose)),
                };
            };
            pose = self.sample(edge, at, t_ns)? * pose;
            at = &edge.parent;
        }
        Err(TfError::Cycle(frame.into()))
    }

    fn sample(&self, edge: &Edge, child: &str, t: u64) -> Result<Isometry3<f64>, TfError> {
        let s = &edge.samples;
        let (first, last) = (s[0], s[s.len() - 1]);
        if edge.is_static {
            return Ok(last.1);
        }
        let i = s.partition_point(|(stamp, _)| *stamp <= t);
        if i > 0 && i < s.len() {
            let ((t0, a), (t1, b)) = (s[i - 1], s[i]);
            let w = (t - t0) as f64 / (t1 - t0) as f64;
            return Ok(a.lerp_slerp(&b, w));
        }
        let nearest = if i == 0 { first } else { last };
        if nearest.0.abs_diff(t) <= self.max_gap_ns {
            return Ok(nearest.1);
        }
        let secs = |ns: u64| ns as f64 / 1e9;
        Err(TfError::NoSampleNear {
            parent: edge.parent.clone(),
            child: child.into(),
            t_s: secs(t),
            gap_s: secs(self.max_gap_ns),
            first_s: secs(first.0),
            last_s: secs(last.0),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::log::ros::{Header, Pose, Quaternion as Q, Time, Vec3};

    fn tf(parent: &str, child: &str, t_ns: u64, xyz: [f64; 3], yaw: f64) -> TransformStamped {
        let (s, c) = (yaw / 2.0).sin_cos();
        TransformStamped {
            header: Header {
                stamp: Time::from_ns(t_ns),
                frame_id: parent.into(),
            },
            child_frame_id: child.into(),
            transform: Pose {
                position: Vec3 {
                    x: xyz[0],
                    y: xyz[1],
                    z: xyz[2],
                },
                orientation: Q {
                    x: 0.0,
                    y: 0.0,
                    z: s,
                    w: c,
                },
            },
        }
    }

    #[test]
    fn a_chain_is_composed_and_interpolated() {
        let mut t = TfTree::default();
        // odom → base_link moves 1 m in x over a second; base_link → camera is static, 1 m
        // up and turned a quarter about z.
        t.insert(&tf("odom", "base_link", 0, [0.0; 3], 0.0), false)
            .unwrap();
        t.insert(
            &tf("odom", "base_link", 1_000_000_000, [1.0, 0.0, 0.0], 0.0),
            false,
        )
        .unwrap();
        t.insert(
            &tf(
                "/base_link",
                "camera",
                0,
                [0.0, 0.0, 1.0],
                std::f64::consts::FRAC_PI_2,
            ),
            true,
        )
        .unwrap();
        let (root, pose) = t.lookup("camera", None, 500_000_000).unwrap();
        assert_eq!(root, "odom");
        let p = pose * nalgebra::Point3::new(1.0, 0.0, 0.0);
        assert!(
            (p - nalgebra::Point3::new(0.5, 1.0, 1.0)).norm() < 1e-9,
            "{p}"
        );
        // Up to base_link only.
        let (root, pose) = t.lookup("camera", Some("base_link"), 0).unwrap();
        assert_eq!(root, "base_link");
        assert!((pose.translation.vector.z - 1.0).abs() < 1e-12);
        // A little past the last sample: the last one; far past it: an error naming the edge.
        let (_, pose) = t.lookup("camera", None, 1_200_000_000).unwrap();
        assert!((pose.translation.vector.x - 1.0).abs() < 1e-12);
        let e = t.lookup("camera", None, 9_000_000_000).unwrap_err();
        assert!(e.to_string().contains("`odom` → `base_link`"), "{e}");
        // A root that is not above the frame; a frame nobody published.
        let e = t.lookup("base_link", Some("camera"), 0).unwrap_err();
        assert!(matches!(e, TfError::NotAbove { .. }), "{e}");
        assert!(matches!(t.lookup("map", None, 0), Err(TfError::Unknown(_))));
        // The root itself.
        assert_eq!(t.lookup("odom", None, 0).unwrap().0, "odom");
    }

    #[test]
    fn a_window_keeps_the_recent_samples_and_the_lookups_within_it() {
        let mut t = TfTree::default();
        for k in 0..100u64 {
            let s = k * 100_000_000;
            t.insert(&tf("odom", "base", s, [k as f64, 0.0, 0.0], 0.0), false)
                .unwrap();
            t.insert(&tf("base", "camera", s, [0.0, 0.0, 1.0], 0.0), true)
                .unwrap();
        }
        let before = t.lookup("camera", None, 9_850_000_000).unwrap();
        t.forget_older_than(1_000_000_000);
        // 9.9 s newest, a 1 s window: the samples at 8.9 … 9.9 s; the static edge its newest.
        assert_eq!(t.edges["base"].samples.len(), 11);
        assert_eq!(t.edges["camera"].samples.len(), 1);
        let after = t.lookup("camera", None, 9_850_000_000).unwrap();
        assert_eq!(before, after);
        assert!(t.lookup("camera", None, 1_000_000_000).is_err());
        // Never fewer than two on a dynamic edge, however old.
        t.forget_older_than(0);
        assert_eq!(t.edges["base"].samples.len(), 2);
    }

    #[test]
    fn bad_transforms_and_cycles_are_errors() {
        let mut t = TfTree::default();
        let mut zero = tf("a", "b", 0, [0.0; 3], 0.0);
        zero.transform.orientation.w = 0.0;
        assert!(t.insert(&zero, false).is_err());
        let nan = tf("a", "b", 0, [f64::NAN, 0.0, 0.0], 0.0);
        assert!(t.insert(&nan, false).is_err());
        assert!(t.insert(&tf("a", "a", 0, [0.0; 3], 0.0), false).is_err());
        t.insert(&tf("a", "b", 0, [0.0; 3], 0.0), true).unwrap();
        t.insert(&tf("b", "a", 0, [0.0; 3], 0.0), true).unwrap();
        assert!(matches!(t.lookup("a", None, 0), Err(TfError::Cycle(_))));
    }
}
