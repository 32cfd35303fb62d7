//! Every parameter of the belief, with its default and why.

use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BeliefParams {
    /// e_T (m): classes whose fitness error is below it are candidates, and it scales the
    /// weight w = 1 − min(e/e_T, 1). The true class fits within 1.5–3 mm (noise and model
    /// sampling); a bowl fits a frying pan's visible body within about 1.8 cm, and the first
    /// view must keep such a look-alike (that is the ambiguity to resolve), while a plate
    /// against a mug (> 3 cm) or a mug against a pan (> 5 cm) fall out. 2.5 cm sits between.
    pub e_t: f32,
    /// A grasp needs the most probable state to fit the last view this well (m; as its weight,
    /// prior penalties included): confidence is normalised, so a lone candidate of a shape the
    /// database lacks — a carton taken for a drinking glass, fitting at about a centimetre —
    /// would be "certain". The true class at its true pose fits within 2.4–3.8 mm over the
    /// built-in and random scenes, under the Kinect noise model of DESIGN §6 at table range.
    /// Over the dev splits of `data/thirdparty` (3 policies, 212 grasps), 197 fitted within
    /// 3.5 mm and all were right; of the 8 above 4.5 mm, 6 were wrong — a duck or a bunny 30–90°
    /// off that still fits a view fairly, the truth not among the hypotheses, its rivals ruled
    /// out, grasped at 0.9–1.0. 4.5 mm sends those to more views (registered afresh by
    /// `Registrar::follow`, started again from by `Belief::restarted`) or to "no class fits".
    /// A sensor noisier than that model needs it raised.
    pub accept_error: f32,
    /// A view that contradicts every hypothesis is tried as a fresh start
    /// (`Belief::restarted`); so is one that every state held fits worse than
    /// `restart_above` (m; as its weight, priors included; 0: only the former). A fresh start
    /// is taken when a fresh state fits the view well and better than the state held by
    /// `restart_gain` (m). The true class fits within 2.4–3.8 mm (see `accept_error`); 1 mm is
    /// about a third of that, well above the noise of e over a view's hundreds of points. On the
    /// dev splits 4 mm decided as 0 did but for one wrong grasp fewer (random policy).
    pub restart_above: f32,
    pub restart_gain: f32,
    /// ε_p: the factor a violated prior puts on a weight. Small enough that one violation
    /// outweighs any difference in fit (w ranges over 0.9 … 1 for good fits), large enough
    /// that one mistaken prior does not erase a hypothesis forever.
    pub epsilon_p: f32,
    /// Q: stop when f = 1 − M reaches Q·(1 − 1/N), N the hypotheses at the first view. The
    /// true hypothesis keeps about 1/N·Π w of the mass, so f can never exceed 1 − 1/N·Π w:
    /// an absolute Q near 1 would never be reached with few hypotheses. Scaled this way, 0.9
    /// means "nine tenths of the removable mass is gone".
    pub q: f32,
    /// ... and the most probable state must hold at least this share of the mass (its
    /// normalised probability, the confidence of the grasp). The mass condition alone is met
    /// by two or three equal survivors once every view has shaved the truth's weight too (its
    /// fit is never perfect: w ≈ 0.9 per view), and a grasp chosen among them is a coin toss;
    /// a wrong grasp costs more than another look.
    pub min_confidence: f64,
    /// A state whose probability has fallen below this share of its start (1/N) is ruled
    /// out: it is never grasped, and when every state is, the outcome is "unknown". 10⁻³: one
    /// violated prior (ε_p) and a poor fit, or two priors; the truth loses about 0.9 per view.
    pub ruled_out: f64,
    /// Hypotheses of one class whose poses are this close (m, deg; modulo the symmetry of a
    /// wholly symmetric class) are one state: two rotation sectors can converge on the same
    /// pose from either side of their boundary.
    pub same_state: [f32; 2],
    /// Rotations spawned about the axis of a class whose matched points are all symmetric.
    pub rotations: usize,
    /// Each such hypothesis stands for its sector of ±π/rotations: at every update it is
    /// re-aligned to the best-fitting rotation within the sector, searched in steps of this
    /// (rad), before it is weighed. Without it the rotation nearest the truth can be 22.5° off
    /// and its handle would be judged where the handle is not (the paper re-aligns hypotheses
    /// to each new measurement too, Discussion 2).
    pub sector_step: f32,
    /// ... moving only when the new rotation's fitness error is this much (m) below the
    /// current pose's, so that views which show no handle (every rotation fits alike) do not
    /// walk it about. Set by the closed-loop runs: 0.2 mm kept hypotheses 10–15° off the
    /// truth, 0.05 mm let them converge.
    pub sector_min_gain: f32,
    /// Target points (evenly drawn) used for that search.
    pub sector_probe: usize,
    /// A rotation held at the edge of its sector next to one that found its best turn inside
    /// its own is one state with it when the belief's confidence is reckoned (`Belief::best`):
    /// its best fit lies past the edge, in its neighbour's sector. Without it a shape whose
    /// views fit turns 20–30° apart almost alike (a duck) splits the mass of one minimum over
    /// three sectors, and the belief never settles though every view agrees. The hypotheses
    /// themselves stay where they are, so a later view that favours the pinned sector is still
    /// heard.
    pub edge_joins: bool,
    /// A state that fitted each of the last `outfit_views` views within `accept_error` has
    /// outfitted a rival that fitted each of them worse than `accept_error + outfit_margin`:
    /// the rival's mass no longer counts against its confidence (`Belief::best`). The weight
    /// w = 1 − e/e_T barely tells 3 mm from 7 mm (0.88 against 0.72 a view), so a bunny's
    /// 180° flip, fitting every view 3–4 mm worse than the truth, kept a fifth to a quarter of
    /// the mass after twelve views and the belief never settled. The margin keeps a dead band
    /// between "fits" and "clearly does not", so that no state is dismissed for falling just
    /// past the threshold the best state just met; several views (from distinct spots: a scan again
    /// from where the last was taken replaces it), so that one partial view's
    /// bias (a sliver behind a box fits many poses alike, or none) dismisses nothing. 0 views:
    /// every hypothesis counts, as in the paper; more than 32 (the views the histories keep)
    /// asks for 32.
    pub outfit_views: usize,
    pub outfit_margin: f32,
    /// A hypothesis of a class with no revolve axis is re-fitted to every view's probe points
    /// by this many ICP iterations at most, pairing points within `refit_pair_distance` (m),
    /// and moves at most `refit_reach` (m, degrees) from where it was spawned: a first view of a
    /// sliver leaves a bunny 1–2 cm and 20–40° off, and the registrar's records of one class
    /// start from turns at least 45° apart.
    pub refit_iterations: usize,
    pub refit_pair_distance: f32,
    pub refit_reach: [f32; 2],
    /// Views whose probes that search keeps: the first and the latest. A view from where an
    /// earlier one was taken replaces it (the same surface again), so an episode of distinct
    /// views keeps them all; a robot scanning on from one spot (`vantage soak`) no longer
    /// makes every update slower than the one before.
    pub max_probe_views: usize,
    /// The observed target is reduced to one point per voxel of this edge (m) before weighing.
    pub fit_voxel: f32,
    /// Obstacle points are reduced to one per voxel of this edge (m) for the collision prior,
    /// whose `min_points` counts these voxels.
    pub obstacle_voxel: f32,
    /// Distances in the fitness error are capped here (m).
    pub fitness_cap: f32,
    pub collision: CollisionParams,
    pub visibility: VisibilityParams,
    pub table: TableParams,
    pub unexplained: UnexplainedParams,
    /// Arm reach from the robot's base (m): a grasp farther away is not feasible.
    pub reach: f32,
    /// An obstacle whose primitive holds at least this share of the decided state's surface
    /// points is a piece of the object the segmenter cut off, and blocks none of its grasps. A
    /// mug's handle parted from its body at their concave junction came out as a 4 cm sphere
    /// beside it, over the handle, and "no feasible grasp" ended a run the belief had right;
    /// an object beside it, fitted by its own primitive, holds none of its surface but where
    /// noise puts a few points through the contact.
    pub piece_of_object: f32,
}

impl Default for BeliefParams {
    fn default() -> Self {
        Self {
            e_t: 0.025,
            accept_error: 0.0045,
            restart_above: 0.004,
            restart_gain: 0.001,
            epsilon_p: 0.01,
            q: 0.9,
            min_confidence: 0.8,
            ruled_out: 1e-3,
            same_state: [0.01, 10.0],
            rotations: 8,
            sector_step: 0.035,
            sector_min_gain: 0.00005,
            sector_probe: 1000,
            edge_joins: true,
            outfit_views: 3,
            outfit_margin: 0.001,
            refit_iterations: 10,
            refit_pair_distance: 0.015,
            refit_reach: [0.04, 40.0],
            max_probe_views: 16,
            fit_voxel: 0.005,
            obstacle_voxel: 0.01,
            fitness_cap: 0.05,
            collision: CollisionParams::default(),
            visibility: VisibilityParams::default(),
            table: TableParams::default(),
            unexplained: UnexplainedParams::default(),
            reach: 1.3,
            piece_of_object: 0.05,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CollisionParams {
    /// An obstacle point collides when it lies this deep (m) inside the hypothesis's volume
    /// (its convex hull): noise puts surface points a few mm inside a touching neighbour.
    pub depth: f32,
    /// Points needed for a violation.
    pub min_points: usize,
}

impl Default for CollisionParams {
    fn default() -> Self {
        Self {
            depth: 0.01,
            min_points: 10,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VisibilityParams {
    /// Model points tested per part (evenly drawn; see `weight::unseen_violation`).
    pub samples: usize,
    /// A model point counts as seen with an observed target point this close (m).
    pub seen_radius: f32,
    /// Violation when more than this share of the points that should be visible were not seen.
    pub max_unseen_share: f32,
    /// ... and at least this many.
    pub min_points: usize,
    /// The first this-many metres of a point's line of sight are not tested for occlusion, so
    /// that a surface point does not hide itself.
    pub self_margin: f32,
    /// The observed obstacles' depth image used to judge what they hide: cells across.
    /// 160 (4 pixels of a 640-wide image): about 7 mm at a metre, finer than the 1 cm voxels
    /// of `obstacle_voxel`, which are splatted over 3 × 3 cells.
    pub depth_cells: usize,
    /// A point counts as hidden by observed obstacle points this much (m) in front of it.
    pub depth_margin: f32,
}

impl Default for VisibilityParams {
    fn default() -> Self {
        Self {
            samples: 300,
            seen_radius: 0.01,
            max_unseen_share: 0.3,
            min_points: 15,
            self_margin: 0.004,
            depth_cells: 160,
            depth_margin: 0.01,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TableParams {
    /// Observed table points deeper than this (m) inside the hypothesis's footprint contradict
    /// it: the table there would be hidden.
    pub depth: f32,
    pub min_points: usize,
}

impl Default for TableParams {
    fn default() -> Self {
        Self {
            depth: 0.01,
            min_points: 5,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct UnexplainedParams {
    /// An observed target point this far (m) from the hypothesis's surface is unexplained by
    /// it: beyond noise (a few mm) and the table's edge points under the object (≤ 1 cm).
    pub distance: f32,
    /// Unexplained points needed for a violation, counted on the target reduced to
    /// `fit_voxel` (10 voxels of 5 mm: a few cm² of surface, a handle's side).
    pub min_points: usize,
    /// ... and more than this share of the observed target.
    pub max_share: f32,
}

impl Default for UnexplainedParams {
    fn default() -> Self {
        Self {
            distance: 0.02,
            min_points: 10,
            max_share: 0.04,
        }
    }
}
