//! Every threshold, iteration count and share of the segmenter, with its default and why.

use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SegmenterParams {
    /// Points drawn (evenly through the scan) for the table RANSAC: plenty for a plane that
    /// covers a large part of the image, and cheap.
    pub plane_samples: usize,
    /// RANSAC iterations for the table: with ≥ 40 % inliers, 100 draws of 3 all miss the table
    /// with probability (1 − 0.4³)¹⁰⁰ ≈ 1.3·10⁻³; in the scans here it holds about 75 %.
    pub plane_iterations: usize,
    /// Inlier band of the table plane (m). Depth noise at 1 m is σ ≈ 2 mm along the ray,
    /// about 1 mm vertically when looking down at 30°; 6 mm is about 5σ.
    pub plane_threshold: f32,
    /// Most tilt of the table's normal from vertical (degrees).
    pub plane_max_tilt_deg: f32,
    /// Inside an object's footprint, band points higher than this (m) are the object's lowest
    /// part (a frying pan's inner bottom is 4 mm up); lower ones are table seen under an
    /// overhang. 2 mm is about 2σ of the vertical noise at 1 m on either side.
    pub footprint_min_height: f32,
    /// Tallest object considered (m above the table); also how far below the hint the table
    /// may lie.
    pub max_object_height: f32,
    /// Points up to this far outside the table's hull still count as on it (m).
    pub table_margin: f32,
    /// Points above the plane up to this far outside the table's hull (m) join a cluster that
    /// stands on the table, never make one: the hull is that of the table *seen*, and an
    /// object's own shadow on it cuts the hull short under a handle reaching toward the table's
    /// edge (a saucepan's 16 cm handle at the far corner lost its outer half, and the belief
    /// then counted the handle missing where the sensor had seen it). A pan's handle is the
    /// longest overhang among the classes.
    pub max_overhang: f32,
    /// Voxel edge for clustering (m): the clusters link voxel centroids, so a coarse grid keeps
    /// the neighbour lists short; 1 cm still resolves a mug's handle.
    pub voxel: f32,
    /// Points of an obstacle used to fit its primitive, drawn evenly from its segment: RANSAC
    /// needs hundreds, not the tens of thousands a near box returns.
    pub fit_points: usize,
    /// Euclidean clustering distance (m), PCL's usual 2 cm. A handle seen past its own body is
    /// often more than 1 cm from the body's visible points (the junction is hidden behind the
    /// body), so less splits objects; objects standing closer than this merge into one cluster.
    pub cluster_tolerance: f32,
    /// A cluster is parted where this tighter tolerance (m) leaves two or more pieces of at
    /// least `min_split_voxels` each: two objects 1–2 cm apart. 1.5 cm still links a 1 cm grid's
    /// diagonal neighbours (1.41 cm), so one surface does not fall apart.
    pub gap_tolerance: f32,
    /// Least size of a piece that stands as its own cluster when parted (voxels): at 1 cm, 40 is
    /// a 6 × 6 cm face; a handle seen past its body is smaller and stays with it.
    pub min_split_voxels: usize,
    /// ... and that is at least this thick (m) across its footprint or in height: a saucepan's
    /// handle seen apart from its body is 2–3 cm both ways; a box's face is tall, a plate wide.
    pub min_split_thickness: f32,
    /// ... and whose lowest point is at most this high above the table (m): it stands there.
    /// 2 cm: a Kinect at 1 m loses the lowest centimetre or so of an object to the table band.
    pub max_split_lift: f32,
    /// Smallest cluster kept, in (1 cm) voxels: smaller ones are noise or slivers.
    pub min_cluster_voxels: usize,
    /// Clusters split by an occluder are joined to the target when the gap between them, up to
    /// this long (m), is hidden from the sensor by other obstacles' primitives all along. 25 cm:
    /// a frying pan's handle tip can show 20 cm from its visible rim.
    pub max_occluded_gap: f32,
    /// ... and when the piece has at most this many points per point of the cluster at the
    /// hint. An occluder cuts pieces off the object the user pointed at (a handle tip, a strip
    /// of rim); a piece larger than what is at the hint is far more often another object whose
    /// near edge happens to lie in the same shadow (a plate behind the box that hides a pan).
    pub max_piece_ratio: f32,
    /// ... and when the piece is no object of its own (fewer than `min_split_voxels`, or
    /// thinner than `min_split_thickness` both across its footprint and in height), or is as
    /// high as the target. A handle's tip or a strip of rim cut off by an occluder is no object
    /// of its own, and a box lying behind a can shows two ends as high as each other; a
    /// neighbour behind the occluder is neither, and in clutter the gap to almost any neighbour
    /// is hidden by something: the target swallowed them (a pot behind a tin joined the box in
    /// front of it). The piece need not reach the table: a sensor looking down over an
    /// occluder sees the neighbour behind it from halfway up. Measured (`vantage bench
    /// segment`; composites from `vantage bench compose --seed 1`, made of learn frames) with
    /// `join_insides` off, before and after: OSD learn 0.914 → 0.930 mean IoU; the simulator's
    /// truth test 5 → 4 of 69 views below IoU 0.95 (random 28's mug no longer takes its
    /// neighbour). Held out, with the rules since then on: composites of `--seed 2` 0.863 →
    /// 0.911 (this rule off → on); OSD's test split 0.679 → 0.780 with `join_insides` (both
    /// off → on, `creases_keep_apart` off). `false` joins every piece.
    pub whole_pieces_apart: bool,
    /// Tops within this (m) are "as high": a Kinect's noise on a box's top edge at a metre, and
    /// the few millimetres a lying box's two ends differ by where it is not quite level.
    pub piece_height_tolerance: f32,
    /// A hint this close to a cluster's point lies on it (m): the cluster is the target whatever
    /// footprints hold the hint. A hint clicked on the cloud is one of its points; 3 mm leaves
    /// room for rounding, and keeps a hint at an object's centre (the simulator's, a previous
    /// estimate's) off a thin object's own surface (a plate's is 1 cm away).
    pub hint_on_surface: f32,
    /// When no cluster holds the hint (on its surface, in its footprint or in its fitted
    /// primitive), the target is the cluster nearest the hint if within this distance (m); else
    /// it is not found, and the planner looks for it. 10 cm: a hint at a pan's centre is up to
    /// its 13 cm radius from what a view shows of it (scene 1 from θ = 1.2 shows its far rim).
    /// Known weakness: a neighbour of the same class 13 cm away, its near side 9.7 cm from the
    /// hint of a wholly hidden target, is taken for it (5 cm fixed that case and lost scene 1's
    /// pan from θ = 1.2).
    pub max_hint_distance: f32,
    /// ... unless that cluster is a whole object standing apart: its primitive holds at least
    /// `whole_fit_share` of its points and its footprint ends more than `neighbour_gap` (m) from
    /// the hint. A primitive fitted to a part of the target (a rim, a sliver) reaches toward
    /// the hint inside it; a neighbour's, fitted to all of it, stops at its own side. Objects
    /// set down by hand stand a few centimetres apart.
    pub whole_fit_share: f32,
    pub neighbour_gap: f32,
    /// Join a container's inside seen over its rim to its outer wall (`insides` in lib.rs).
    /// On by default since a cluttered development set could say where it misjoins: OSD learn
    /// composites (`vantage bench compose --seed 1`) 0.849 → 0.876 mean IoU, OSD learn (tuned
    /// on) 0.930 → 0.952 (every bowl and pot ≥ 0.8); the simulator's truth test 4 → 3 of 69
    /// views below 0.95 (random 41's saucepan whole); random:100 greedy 100 % at seeds 0 and
    /// 37000. Held out, with the rules since then on: composites of `--seed 2` 0.885 → 0.911
    /// (this rule off → on); on OSD's test split its cylindric frames lose, 0.856 → 0.814
    /// (before `creases_keep_apart`), though the split as a whole gains with
    /// `whole_pieces_apart` (see there). Earlier, before `whole_pieces_apart`, it was left off: OSD's test split did not
    /// gain (0.673 → 0.672, measured twice, so no clean hold-out for it: boxes fell at first,
    /// as a box's flat top fits a wide sphere, until only a wall may hold an inside), and in
    /// the simulator a saucepan (random-41, seed 0) whose wall it joined grew large enough to
    /// take a whole occluder 20 cm away as a piece, which `whole_pieces_apart` now stops.
    pub join_insides: bool,
    /// A cluster is a container's inside, and joins it, when at least this share of its voxels
    /// lies within the upright cylinder or sphere fitted to another cluster, by `inside_margin`
    /// (m). A bowl's inside seen over its rim lies wholly within its outer wall's cylinder; a
    /// neighbour standing beside a can, or leaning on it, keeps most of itself outside. 1 cm
    /// of margin: a Kinect's noise at a metre and the wall's own thickness.
    pub inside_share: f32,
    pub inside_margin: f32,
    /// Cell edge of the downsampled table points kept for the belief (m).
    pub table_cell: f32,
    /// Radius of the normal estimation for the cylinder fit (m), over the `fit_points`.
    pub normal_radius: f32,
    pub primitives: PrimitiveParams,
    /// Where touching objects are parted (concave creases between voxel patches).
    pub convexity: crate::ConvexityParams,
    /// Seed of the RANSAC draws: the same scan and seed give the same segments.
    pub seed: u64,
}

impl Default for SegmenterParams {
    fn default() -> Self {
        Self {
            plane_samples: 2000,
            plane_iterations: 100,
            plane_threshold: 0.006,
            plane_max_tilt_deg: 10.0,
            footprint_min_height: 0.002,
            max_object_height: 0.6,
            table_margin: 0.01,
            max_overhang: 0.2,
            voxel: 0.01,
            fit_points: 1000,
            cluster_tolerance: 0.02,
            gap_tolerance: 0.015,
            min_split_voxels: 40,
            min_split_thickness: 0.04,
            max_split_lift: 0.02,
            min_cluster_voxels: 5,
            max_occluded_gap: 0.25,
            max_piece_ratio: 1.0,
            whole_pieces_apart: true,
            piece_height_tolerance: 0.02,
            hint_on_surface: 0.003,
            max_hint_distance: 0.1,
            whole_fit_share: 0.8,
            neighbour_gap: 0.05,
            join_insides: true,
            inside_share: 0.9,
            inside_margin: 0.01,
            table_cell: 0.01,
            normal_radius: 0.02,
            primitives: PrimitiveParams::default(),
            convexity: crate::ConvexityParams::default(),
            seed: 0,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PrimitiveParams {
    /// RANSAC draws per shape; the search stops early once `good_enough_share` is reached.
    pub iterations: usize,
    pub good_enough_share: f32,
    /// A point is an inlier within this distance of the surface (m): about 2σ of the noise.
    pub inlier_distance: f32,
    /// A sphere or cylinder is accepted when this share of its points are inliers; otherwise
    /// the obstacle becomes a box, the most conservative shape.
    pub min_inlier_share: f32,
    /// Most tilt of a cylinder's axis from vertical (degrees); the primitive itself is vertical.
    pub cylinder_max_tilt_deg: f32,
    /// A cylinder inlier's normal must be within this angle of the radial direction (degrees).
    pub normal_tolerance_deg: f32,
    /// Radii outside this range (m) are not plausible obstacles of these kinds.
    pub min_radius: f32,
    pub max_radius: f32,
}

impl Default for PrimitiveParams {
    fn default() -> Self {
        Self {
            iterations: 300,
            good_enough_share: 0.95,
            inlier_distance: 0.004,
            min_inlier_share: 0.8,
            cylinder_max_tilt_deg: 10.0,
            normal_tolerance_deg: 25.0,
            min_radius: 0.01,
            max_radius: 0.3,
        }
    }
}
