//! Every parameter of the registrar, with its default and why.

use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RegistrarParams {
    /// Voxel edge to which the target segment and the template views are reduced (m).
    pub voxel: f32,
    /// Radius of the PCA normals (m): about three voxels, enough neighbours for a plane.
    pub normal_radius: f32,
    /// Radius of the FPFH neighbourhoods (m): larger than the normal radius (Rusu et al.),
    /// small enough that a handle's features differ from a body's.
    pub feature_radius: f32,
    /// Base angles (evenly spaced) and torso heights of the virtual scans a template is made
    /// of: a template must be sampled as the sensor samples the object.
    pub template_azimuths: usize,
    pub template_torsos: Vec<f32>,
    /// The merged views keep one described point per voxel of this edge (m). Finer than
    /// `voxel`: a point seen from several sides keeps several of its view-dependent features.
    pub template_voxel: f32,
    /// Target points (evenly drawn) whose feature neighbours are looked up for SAC-IA.
    pub keypoints: usize,
    /// Feature-space neighbours among which a correspondence is drawn: the nearest
    /// `feature_neighbours` of the `feature_pool` nearest that lie at the keypoint's height.
    pub feature_neighbours: usize,
    pub feature_pool: usize,
    /// SAC-IA draws of two correspondences; the search stops early at a score of
    /// `good_score` (m), about the sensor noise: no later draw can do meaningfully better.
    pub sac_iterations: usize,
    pub good_score: f32,
    /// The two target points of a draw are at least this far apart in xy (m).
    pub min_sample_distance: f32,
    /// Prerejection: the two edges' xy lengths differ by at most this share.
    pub edge_tolerance: f32,
    /// Prerejection: a correspondence's heights above the table differ by at most this (m).
    pub z_tolerance: f32,
    /// SAC-IA scores a pose by the mean distance of these many target points (evenly drawn) to
    /// the model, each distance truncated at `truncation` (m).
    pub score_points: usize,
    pub truncation: f32,
    /// For a class with a handle (a revolve axis, not symmetric as a whole): this many
    /// rotations of the SAC-IA pose about the axis are scored and ICP starts from the best.
    /// The body fits at any rotation; only the handle decides, and SAC-IA may miss it. 72 is
    /// 5° steps: a 25 cm handle lands within 1 cm of its place at the best one.
    pub axis_rotations: usize,
    /// ICP starts from this many of the best-scored of those rotations and the pose with the
    /// lowest fitness error is kept. From the best alone, a view showing a sliver of handle
    /// (22 %) left a mug 6.8° off with e 1.53 mm where ICP from the truth reached 1.50 mm: the
    /// step next to the best is then nearer the truth. 0 is taken as 1.
    pub rotation_starts: usize,
    /// A class with a handle whose round body is most of it (a mug, a pan; not a duck) is also
    /// fitted (ICP from the best of `axis_rotations` turns) with its body's axis where the
    /// best-fitting wholly round class has its axis, when that class fits the view better and
    /// the handle class's own fit is under this (m; 0: never). A mug
    /// whose handle a view hides is a round body there, and SAC-IA had placed it 6–7 cm off
    /// (fits of 3.6–5.5 mm) in three scenes of the dev splits; it then fell to the visibility
    /// prior in one view, and a drinking glass or tumbler was grasped at 0.89–0.99. The fit with
    /// the lower error is kept. Over 1024 such second fits on the dev splits, none from a fit of
    /// 9.5 mm or more came under 5.4 mm (a class of another size: a pan where a glass stands),
    /// so 1 cm spares those, two thirds of them.
    pub round_body_below: f32,
    /// A class with no revolve axis (a bunny) keeps up to this many distinct fits of the first
    /// view as records of their own, lowest e first: nothing turns its fit later as the belief
    /// turns a handle's, so a first view that fits it about 5 cm and a half-turn off (a sliver,
    /// its telling side hidden) would otherwise leave no hypothesis near the truth, and each
    /// later view would contradict the one there is. 8 starts 45° apart leave every yaw within
    /// 22.5° of one, inside ICP's reach (as `fallback_turns`); with 4 (half the turn covered)
    /// a bunny 43° from its nearest record was grasped at 0.93 after one view. 0 is taken as 1.
    pub pose_records: usize,
    /// Their ICP starts are the best-scored turns about the footprint's centre at least this
    /// far apart (degrees): neighbouring turns fall into one minimum.
    pub record_turn_gap: f32,
    /// Two fits closer than this in position (m) and yaw (degrees) are one record; so are two
    /// that put the class's surface in the same place, within `same_surface` (m, mean): a box's
    /// half-turn. 2 mm is under the fit error of the true class (1.2–2.1 mm is the fit to noisy
    /// points; the model against itself is exact), far under a bunny's 45° turn.
    pub distinct_pose: [f32; 2],
    pub same_surface: f32,
    /// A later view that no record of any class fits within this (m) is registered afresh
    /// as well (`Registrar::follow`). At its true pose the true class fits a first view within
    /// 1.2–2.1 mm here, other classes from 2.6 mm up (60 random views each of the built-in and
    /// the `data/thirdparty` classes). 5 mm: the dev splits decided alike at 2.5 mm, which
    /// registered a quarter of the later built-in views twice (40–80 ms each); registering only
    /// classes with no axis again lost 2 of 60 built-in `behind` scenes (a mug 7 cm off behind
    /// the box). A noisier sensor only makes this run more often: the fresh fits replace the
    /// refined ones only when they fit better.
    pub reregister_above: f32,
    /// A later view whose target has at least this many times the voxels that the
    /// best-supported record before it matched (`Fitness::correspondences`) is registered
    /// afresh as well: ICP only refines, and a record fitted to a sliver stays in the local
    /// minimum the sliver left it in once the object is in view. The case (third-party
    /// `behind-126`, seed 100): a first view of 16 voxels left the duck 13° off; the second
    /// showed 159 voxels, refined it stayed 12° off (e 2.0 mm), a fresh search found it 2° off
    /// (1.6 mm), and it was grasped wrong at 1.00. A view that merely shows the target again
    /// never doubles it, so this costs a second registration only after a sliver. Dev splits
    /// (greedy): third-party behind:40 seed 100 38 → 39 of 40 right (no wrong grasp left),
    /// behind:60 seed 200 58 → 59 (the random policy 58 → 57: a bunny's rival pose kept mass
    /// for 12 views); built-in random:100 seed 0 and behind:40 seed 300 run for run the same.
    /// Held out (never tuned on): third-party behind:50 and random:50 seed 9500, greedy 49 → 50
    /// and 47 → 48, nothing lost; seeds 9100 and 6666 and the built-in splits unchanged.
    pub reregister_growth: f32,
    /// When SAC-IA finds no pose, ICP starts from the class placed behind the segment at this
    /// many even turns: 8 puts the nearest within 22.5° of any yaw, inside ICP's reach.
    pub fallback_turns: usize,
    /// Spacing of the model surface points used for scores and ICP (m).
    pub model_spacing: f32,
    /// ICP iterates on at most this many target points (evenly drawn); the fitness uses all.
    pub icp_points: usize,
    /// ICP: pairs farther apart than this (m) are not used to move the pose.
    pub max_correspondence_distance: f32,
    pub icp_iterations: usize,
    /// ICP iterations of a later view, which starts from the previous pose: close already.
    pub refine_iterations: usize,
    /// Distances in the fitness error are capped here (m); see `Fitness::error`.
    pub fitness_cap: f32,
    /// ICP stops when the pose moves less than this (m, and rad). Many iterations may be needed:
    /// a body symmetric about its axis leaves yaw to a sliver of handle, which pulls weakly.
    pub icp_epsilon: f32,
    /// A symmetry label counts as matched when at least this many target points (and this
    /// share of the correspondences) lie within `label_distance` (m) of model points carrying
    /// it: a few points at a handle's root do not show the handle.
    pub label_min_points: usize,
    pub label_min_share: f32,
    pub label_distance: f32,
    pub seed: u64,
}

impl Default for RegistrarParams {
    fn default() -> Self {
        Self {
            voxel: 0.007,
            normal_radius: 0.02,
            feature_radius: 0.03,
            template_azimuths: 8,
            template_torsos: vec![0.0, 0.33],
            template_voxel: 0.007,
            keypoints: 100,
            feature_neighbours: 8,
            feature_pool: 24,
            sac_iterations: 1000,
            good_score: 0.003,
            min_sample_distance: 0.03,
            edge_tolerance: 0.1,
            z_tolerance: 0.01,
            score_points: 100,
            truncation: 0.02,
            axis_rotations: 72,
            rotation_starts: 3,
            round_body_below: 0.01,
            pose_records: 8,
            record_turn_gap: 45.0,
            distinct_pose: [0.01, 10.0],
            same_surface: 0.002,
            reregister_above: 0.005,
            reregister_growth: 2.0,
            fallback_turns: 8,
            model_spacing: 0.002,
            icp_points: 400,
            max_correspondence_distance: 0.015,
            icp_iterations: 60,
            refine_iterations: 10,
            fitness_cap: 0.05,
            icp_epsilon: 1e-4,
            label_min_points: 20,
            label_min_share: 0.02,
            label_distance: 0.005,
            seed: 0,
        }
    }
}
