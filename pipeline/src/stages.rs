//! The four stages of the method (DESIGN §1) as [`Stage`]s: segment, register, weigh the
//! hypotheses, plan. Each wraps its library and decides, once for both modes, what happens when
//! a view fails (no target segment, no fit) and what carries over to the next seq.

use std::borrow::Cow;

use belief::{Belief, BeliefParams, Camera, Candidate, ClassModel, Observation};
use cloud::{Point, Primitive};
use planner::{Command, Planner, PlannerParams, Policy, Situation};
use registrar::template::Template;
use registrar::{ClassFit, Registrar, Target};
use segmenter::{segment, SegmentError, SegmenterInput, SegmenterParams};
use serde::{Deserialize, Serialize};
use world::sim::CameraParams;
use world::{Rig, RobotPose};

use crate::channels::{
    Decision, Labelled, Scan, SegmentStatus, Segments, SegmentsInfo, MAX_PRIMITIVES,
};
use crate::params::StageParams;
use crate::stage::Stage;

/// Step 1: a scan into table, target and obstacles. Keeps nothing between scans.
pub struct SegmentStage {
    pub params: SegmenterParams,
}

/// A segmentation and, when it failed or lost obstacles, why.
pub struct Segmented {
    pub segments: Segments<'static>,
    pub note: Option<String>,
}

fn status_of(e: &SegmentError) -> SegmentStatus {
    match e {
        SegmentError::EmptyScan => SegmentStatus::EmptyScan,
        SegmentError::NoFinitePoints(_) => SegmentStatus::NoFinitePoints,
        SegmentError::BadHint => SegmentStatus::BadHint,
        SegmentError::NoTable { .. } => SegmentStatus::NoTable,
        SegmentError::NothingOnTable => SegmentStatus::NothingOnTable,
        SegmentError::TargetNotFound { .. } => SegmentStatus::TargetNotFound,
    }
}

impl Stage for SegmentStage {
    const NAME: &'static str = "segmenter";
    type Input<'a> = &'a Scan<'a>;
    type Output = Segmented;
    type State = ();

    fn step(&self, _seq: u64, scan: &Scan<'_>, _before: Option<&()>) -> (Segmented, ()) {
        let mut info = SegmentsInfo {
            sensor_pose: scan.sensor_pose,
            robot: scan.robot,
            hint: scan.hint,
            ..Default::default()
        };
        let t = scan.sensor_pose.translation.vector;
        let input = SegmenterInput {
            points: &scan.points,
            sensor: Point::new(t.x, t.y, t.z),
            hint: scan.hint,
        };
        let seg = match segment(&input, &self.params) {
            Ok(seg) if !seg.target.is_empty() => seg,
            Ok(_) => {
                info.status = SegmentStatus::TargetNotFound;
                let note = Some("segmentation: the target segment is empty".to_string());
                return (Segmented::failed(info, note), ());
            }
            Err(e) => {
                // The obstacles still go out: the planner looks for the target behind them.
                if let SegmentError::TargetNotFound { scene, .. } = &e {
                    let mut out = segmented(scan, scene);
                    out.segments.info.status = SegmentStatus::TargetNotFound;
                    out.note = Some(format!("segmentation: {e}"));
                    return (out, ());
                }
                info.status = status_of(&e);
                let note = Some(format!("segmentation: {e}"));
                return (Segmented::failed(info, note), ());
            }
        };
        (segmented(scan, &seg), ())
    }

    fn note(out: &Segmented) -> Option<String> {
        out.note.clone()
    }
}

/// A scan's segmentation as the segments channel carries it: the target's points, then each
/// obstacle's, then the table's, labelled; the first [`MAX_PRIMITIVES`] obstacle primitives.
pub fn segmented(scan: &Scan<'_>, seg: &segmenter::Segments) -> Segmented {
    let mut info = SegmentsInfo {
        sensor_pose: scan.sensor_pose,
        robot: scan.robot,
        hint: scan.hint,
        ..Default::default()
    };
    let n = seg.table.normal;
    info.table_plane = [n.x, n.y, n.z, seg.table.d];
    info.primitives = seg.obstacles.iter().map(|o| o.primitive).collect();
    let note = (info.primitives.len() > MAX_PRIMITIVES).then(|| {
        format!(
            "{} obstacles, a segments message carries {MAX_PRIMITIVES} primitives; the rest are labelled without one",
            info.primitives.len()
        )
    });
    info.primitives.truncate(MAX_PRIMITIVES);
    let label = |i: usize, label: u32| Labelled {
        point: scan.points[i],
        label,
    };
    let mut points: Vec<Labelled> = seg
        .target
        .iter()
        .map(|&i| label(i, Labelled::TARGET))
        .collect();
    for (k, ob) in seg.obstacles.iter().enumerate() {
        let l = Labelled::OBSTACLE_BASE + k as u32;
        points.extend(ob.indices.iter().map(|&i| label(i, l)));
    }
    points.extend(seg.table_points.iter().map(|&point| Labelled {
        point,
        label: Labelled::TABLE,
    }));
    let segments = Segments {
        info,
        points: Cow::Owned(points),
    };
    Segmented { segments, note }
}

impl Segmented {
    fn failed(info: SegmentsInfo, note: Option<String>) -> Self {
        Self {
            segments: Segments {
                info,
                points: Cow::Owned(Vec::new()),
            },
            note,
        }
    }
}

/// Step 2: every class fitted to the target. The first view of a run (no fits before) gets
/// SAC-IA and ICP, a later one ICP from the fits before it (and SAC-IA again when none of them
/// fits it, `Registrar::follow`); a failed view fits nothing and keeps the fits before it for
/// the next.
pub struct RegisterStage {
    pub registrar: Registrar,
    /// The database's classes: fits of others (a `--state` folder of another database) are
    /// left out, never indexed.
    pub classes: usize,
}

impl RegisterStage {
    /// The stage over templates of every class of the database, in its order
    /// ([`crate::Derived`]).
    pub fn new(templates: Vec<Template>, params: &StageParams) -> Self {
        Self {
            classes: templates.len(),
            registrar: Registrar::with_templates(params.registrar.clone(), templates),
        }
    }
}

impl Stage for RegisterStage {
    const NAME: &'static str = "registrar";
    type Input<'a> = &'a Segments<'a>;
    type Output = Vec<ClassFit>;
    type State = Vec<ClassFit>;

    fn step(
        &self,
        _seq: u64,
        seg: &Segments<'_>,
        before: Option<&Vec<ClassFit>>,
    ) -> (Vec<ClassFit>, Vec<ClassFit>) {
        if !seg.ok() {
            return (Vec::new(), before.cloned().unwrap_or_default());
        }
        let points = seg.target();
        let t = seg.info.sensor_pose.translation.vector;
        let target = Target {
            points: &points,
            sensor: Point::new(t.x, t.y, t.z),
            table_z: seg.info.table_z_under(&points),
        };
        let prev: Vec<ClassFit> = (before.into_iter().flatten())
            .filter(|f| f.class_index < self.classes)
            .cloned()
            .collect();
        let fits = if prev.is_empty() {
            self.registrar.register(&target)
        } else {
            self.registrar.follow(&target, &prev)
        };
        (fits.clone(), fits)
    }
}

/// The registrar's fits as the belief takes them (those of classes it knows).
pub fn candidates(fits: &[ClassFit], classes: usize) -> Vec<Candidate> {
    fits.iter()
        .filter(|f| f.class_index < classes)
        .map(|f| Candidate {
            class_index: f.class_index,
            pose: f.pose,
            error: f.fitness.error,
            symmetry_labels: f.fitness.symmetry_labels,
        })
        .collect()
}

/// Steps 3–5: the hypotheses spawned from the first fits of a run, then weighed by every view
/// that has a target and fits; a view without them leaves the belief as it was, and a view
/// the states held fit poorly may start it again from that view (`Belief::restarted`).
pub struct BeliefStage<'m> {
    pub models: &'m [ClassModel],
    pub params: BeliefParams,
    /// The camera's intrinsics; its pose comes with each view.
    pub camera: CameraParams,
}

impl<'m> BeliefStage<'m> {
    pub fn new(models: &'m [ClassModel], params: &StageParams) -> Self {
        Self {
            models,
            params: params.belief.clone(),
            camera: params.pr2.camera.clone(),
        }
    }
}

/// The belief after a view, as the belief channel carries it, and why the view was not applied.
pub struct Believed {
    pub belief: Belief,
    pub note: Option<String>,
}

/// The belief as its channel carries it: per hypothesis what the planner reads (class, pose,
/// anchor, probability, weight, prior flags, whether the handle was seen) and the counts; not
/// the fitness errors and probes that only the belief's own next update uses. The closed loop hands the
/// planner this too, so that both modes plan from the same thing.
pub fn as_sent(b: &Belief) -> Belief {
    Belief {
        hypotheses: b
            .hypotheses
            .iter()
            .map(|h| belief::Hypothesis {
                last_error: 0.0,
                ..*h
            })
            .collect(),
        initial_count: b.initial_count,
        steps: b.steps,
        probes: Vec::new(),
    }
}

impl Stage for BeliefStage<'_> {
    const NAME: &'static str = "belief";
    type Input<'a> = (&'a [ClassFit], &'a Segments<'a>);
    type Output = Believed;
    type State = Belief;

    fn step(
        &self,
        _seq: u64,
        (fits, seg): (&[ClassFit], &Segments<'_>),
        before: Option<&Belief>,
    ) -> (Believed, Belief) {
        let candidates = candidates(fits, self.models.len());
        // A run whose first views had no target starts with the first that has one; one whose
        // first view no class fitted (every state ruled out by the view it came from: a sliver,
        // a merged segment) starts again from the next view, which the planner chose to show
        // the target from a new side (`PlannerParams::views_before_unknown`).
        let started = before.filter(|b| {
            let begun = b.steps > 0 || !b.hypotheses.is_empty();
            let past_its_first_view = b.steps > 1 || b.viable(self.models, &self.params);
            begun && past_its_first_view
        });
        // A belief spawned from this very view is not started again from it.
        let continued = started.is_some();
        let mut belief = match started {
            Some(b) => b.clone(),
            None => Belief::spawn(&candidates, self.models, &self.params),
        };
        // A state kept under another database (`--state`) may name classes this one lacks.
        belief
            .hypotheses
            .retain(|h| h.class_index < self.models.len());
        let target = seg.target();
        let mut note = None;
        if seg.ok() && !candidates.is_empty() && !target.is_empty() {
            let obs = Observation {
                target: &target,
                obstacle_points: &seg.obstacles(),
                primitives: &seg.info.primitives,
                table_points: &seg.table(),
                table_z: seg.info.table_z_under(&target),
                camera: Camera::new(seg.info.sensor_pose, &self.camera),
            };
            note = belief.observe(&obs, &candidates, self.models, &self.params, continued);
        }
        let out = Believed {
            belief: as_sent(&belief),
            note,
        };
        (out, belief)
    }

    fn note(out: &Believed) -> Option<String> {
        out.note.clone()
    }
}

/// Step 6: the next view, or the grasp, or giving up. The planner (its per-class caches) is
/// built once and lent: the closed loop runs many scenes with one.
pub struct PlanStage<'p, 'm> {
    pub planner: &'p Planner<'m>,
    pub rig: Option<Rig>,
    /// The camera height with the torso down, for a rig measured from the scans.
    pub head_height: f32,
}

/// What the planner keeps over a run: the robot's poses so far, and the obstacles and table of
/// the last view that had a target (a view that lost it does not make the obstacles vanish).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PlanState {
    pub history: Vec<RobotPose>,
    pub primitives: Vec<Primitive>,
    /// The table top under the target, and at the table centre (where the camera aims).
    pub table_z: Option<f32>,
    pub table_height: Option<f32>,
    /// The target's horizontal span and height above the table, the largest seen (m).
    #[serde(default)]
    pub target_size: Option<[f32; 2]>,
    /// The same as at least two views showed it: per component the second largest of the
    /// views' (m), `None` before a second view showed the target. One view's segment can hold
    /// a neighbour merged into the target; what the planner takes as "larger than every class"
    /// is this.
    #[serde(default)]
    pub target_size_again: Option<[f32; 2]>,
    /// Views that showed the target.
    #[serde(default)]
    pub target_views: usize,
}

impl PlanState {
    /// One more view's target size into the largest and the second largest seen.
    pub fn saw_target_size(&mut self, size: [f32; 2]) {
        if let Some(largest) = self.target_size {
            let again = self.target_size_again.unwrap_or([0.0; 2]);
            self.target_size_again = Some([0, 1].map(|k| again[k].max(largest[k].min(size[k]))));
            self.target_size = Some([0, 1].map(|k| largest[k].max(size[k])));
        } else {
            self.target_size = Some(size);
        }
    }
}

/// A target's horizontal span (its widest extent over 16 directions, within 2 % of its
/// largest point-to-point distance) and its height above the table `table_z`.
pub fn target_size(target: &[cloud::Point], table_z: f32) -> Option<[f32; 2]> {
    if target.is_empty() {
        return None;
    }
    let span = (0..16)
        .map(|k| {
            let (sin, cos) = (k as f32 * std::f32::consts::PI / 16.0).sin_cos();
            let (lo, hi) = target
                .iter()
                .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), p| {
                    let d = p.x * cos + p.y * sin;
                    (lo.min(d), hi.max(d))
                });
            hi - lo
        })
        .fold(0.0f32, f32::max);
    let top = target.iter().map(|p| p.z).fold(f32::NEG_INFINITY, f32::max);
    Some([span, (top - table_z).max(0.0)])
}

/// The planner of `params` (its policy `policy` when given) over the derived models and views
/// ([`crate::Derived`] with both).
pub fn planner<'m>(
    derived: &'m crate::Derived,
    params: &StageParams,
    policy: Option<Policy>,
) -> Planner<'m> {
    let planner = PlannerParams {
        policy: policy.unwrap_or(params.planner.policy),
        ..params.planner.clone()
    };
    let camera = params.pr2.camera.clone();
    if derived.views.len() != derived.models.len() {
        // Views not derived with these models: the planner samples its own and casts them as
        // it plans (the same decisions, slower first plans).
        return Planner::new(&derived.models, camera, planner, params.belief.clone());
    }
    Planner::with_views(
        &derived.models,
        derived.views.clone(),
        camera,
        planner,
        params.belief.clone(),
    )
}

impl<'p, 'm> PlanStage<'p, 'm> {
    pub fn new(planner: &'p Planner<'m>, params: &StageParams) -> Self {
        Self {
            planner,
            rig: params.rig,
            head_height: params.pr2.head_height,
        }
    }
}

impl Stage for PlanStage<'_, '_> {
    const NAME: &'static str = "planner";
    type Input<'a> = (&'a Belief, &'a Segments<'a>);
    type Output = Decision;
    type State = PlanState;

    fn step(
        &self,
        _seq: u64,
        (belief, seg): (&Belief, &Segments<'_>),
        before: Option<&PlanState>,
    ) -> (Decision, PlanState) {
        // Hypotheses of classes this database lacks (another process's belief): left out.
        let known;
        let belief = if belief
            .hypotheses
            .iter()
            .all(|h| h.class_index < self.planner.models.len())
        {
            belief
        } else {
            known = Belief {
                hypotheses: (belief.hypotheses.iter())
                    .filter(|h| h.class_index < self.planner.models.len())
                    .copied()
                    .collect(),
                probes: Vec::new(),
                ..*belief
            };
            &known
        };
        let mut state = before.cloned().unwrap_or_default();
        state.history.push(seg.info.robot);
        if seg.ok() {
            let target = seg.target();
            let table_z = seg.info.table_z_under(&target);
            state.target_views += 1;
            state.table_z = Some(table_z);
            state.table_height = Some(seg.info.table_z_at(0.0, 0.0).unwrap_or(table_z));
            state.primitives = seg.info.primitives.clone();
            if let Some(size) = target_size(&target, table_z) {
                state.saw_target_size(size);
            }
        }
        // No view has shown the target yet: this view's table and obstacles are what to look
        // past for it.
        let searching = state.target_size.is_none() && belief.hypotheses.is_empty();
        let not_found = seg.info.status == SegmentStatus::TargetNotFound;
        if searching && not_found {
            let hint = seg.info.hint;
            if let Some(z) = seg.info.table_z_at(hint.x, hint.y) {
                state.table_z = Some(z);
                state.table_height = Some(seg.info.table_z_at(0.0, 0.0).unwrap_or(z));
            }
            state.primitives = seg.info.primitives.clone();
        }
        let rig = self.rig.unwrap_or(Rig {
            radius: world::scene::RobotStart::default().radius,
            head_height: self.head_height,
            table_height: state.table_height.unwrap_or_default(),
        });
        if belief.hypotheses.is_empty() && !seg.ok() && !not_found && state.history.len() == 1 {
            let why = format!(
                "target not visible at the first view ({})",
                seg.info.status.describe()
            );
            let decision = Decision {
                command: Command::GiveUp { why },
                unknown: true,
                believed: None,
            };
            return (decision, state);
        }
        let situation = Situation {
            belief,
            primitives: &state.primitives,
            table_z: state.table_z.unwrap_or(rig.table_height),
            history: &state.history,
            rig: &rig,
            target_size: state.target_size_again,
            target_views: state.target_views,
        };
        if searching && not_found {
            // Not seen is not unknown: giving up here means the target was not found.
            let decision = Decision {
                command: self.planner.search(&situation, seg.info.hint),
                unknown: false,
                believed: None,
            };
            return (decision, state);
        }
        let command = self.planner.next(&situation);
        let decision = Decision {
            unknown: matches!(command, Command::GiveUp { .. })
                && !belief.fits(self.planner.models, &self.planner.belief_params),
            // A move while no class fits (a look from a new side) believes nothing.
            believed: (matches!(command, Command::Move { .. })
                && belief.viable(self.planner.models, &self.planner.belief_params))
            .then(|| belief.best(self.planner.models, &self.planner.belief_params))
            .flatten()
            .map(|(h, _)| (h.class_index, h.pose)),
            command,
        };
        (decision, state)
    }
}

#[cfg(test)]
mod tests {
    use super::{target_size, PlanState};
    use cloud::Point;

    #[test]
    fn a_target_is_as_large_as_two_views_showed_it() {
        let mut state = PlanState::default();
        // The first view's segment took in a tall neighbour.
        state.saw_target_size([0.55, 0.19]);
        assert_eq!(state.target_size_again, None);
        state.saw_target_size([0.2, 0.08]);
        assert_eq!(state.target_size_again, Some([0.2, 0.08]));
        assert_eq!(state.target_size, Some([0.55, 0.19]));
        // Per component: a third view wider but lower than the first.
        state.saw_target_size([0.6, 0.1]);
        assert_eq!(state.target_size_again, Some([0.55, 0.1]));
        assert_eq!(state.target_size, Some([0.6, 0.19]));
    }

    #[test]
    fn a_target_size_is_its_widest_span_and_its_height_above_the_table() {
        assert_eq!(target_size(&[], 0.7), None);
        // A 0.3 × 0.4 m rectangle's corners: the span is its diagonal, 0.5 m, within 2 %.
        let corners = [(0.0, 0.0), (0.3, 0.0), (0.3, 0.4), (0.0, 0.4)]
            .map(|(x, y)| Point::new(x + 1.0, y - 2.0, 0.75));
        let [span, height] = target_size(&corners, 0.7).unwrap();
        assert!((0.49..=0.5001).contains(&span), "{span}");
        assert!((height - 0.05).abs() < 1e-6, "{height}");
        // Points below the table do not make it negative.
        assert_eq!(
            target_size(&[Point::new(0.0, 0.0, 0.5)], 0.7),
            Some([0.0, 0.0])
        );
    }
}
