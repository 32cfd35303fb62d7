//! The `belief` process: `vantage/registrations` and `vantage/segments` in, `vantage/belief` out.
//!
//! Registrations of seq n are paired with the segments of seq n. The first pair of a run
//! spawns the hypotheses; each later one (seq = previous + 1) updates them. A failed
//! segmentation (no registrations) leaves the belief as it is and says so again.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::{Context, Result};
use belief::{class_models, Belief, BeliefParams, Camera, Candidate, Observation};
use clap::Parser;
use cloud::{Point, Primitive};
use nalgebra::Isometry3;
use wire::messages::{
    BeliefHeader, HypothesisRecord, LabelledPoint, Registration, RegistrationsHeader,
    SegmentsHeader, Stamp, WirePose2, LABEL_OBSTACLE_BASE, LABEL_TABLE, LABEL_TARGET,
};
use wire::services::{BELIEF, REGISTRATIONS, SEGMENTS};
use wire::{Inbox, Outbox, Services};
use world::{Database, Pr2Params};

#[derive(Parser)]
#[command(about = "Keeps the hypotheses about the target and their probabilities")]
struct Args {
    #[arg(long, default_value = "vantage")]
    prefix: String,
    /// `builtin` or a database manifest TOML.
    #[arg(long, default_value = "builtin")]
    db: String,
    /// A TOML file of BeliefParams; defaults for whatever it leaves out.
    #[arg(long)]
    params: Option<PathBuf>,
    /// Keep the belief after each view here, for a restart after a crash.
    #[arg(long)]
    state: Option<PathBuf>,
}

fn main() -> ExitCode {
    wire::stage::exit_code("belief", run(Args::parse()))
}

/// One segments message, owned, as the belief needs it.
struct Segments {
    target: Vec<Point>,
    obstacles: Vec<Point>,
    table: Vec<Point>,
    primitives: Vec<Primitive>,
    table_z: f32,
    camera: Camera,
}

fn owned(h: &SegmentsHeader, payload: &[LabelledPoint]) -> Segments {
    let pick = |f: &dyn Fn(u32) -> bool| {
        payload
            .iter()
            .filter(|l| f(l.label))
            .map(|l| l.point.0)
            .collect::<Vec<_>>()
    };
    let target = pick(&|l| l == LABEL_TARGET);
    let table_z = h.table_z_under(&target);
    let pose = Isometry3::from(h.sensor_pose);
    let cam = Pr2Params::default().camera;
    Segments {
        obstacles: pick(&|l| l >= LABEL_OBSTACLE_BASE),
        table: pick(&|l| l == LABEL_TABLE),
        primitives: h.cloud_primitives(),
        target,
        table_z,
        camera: Camera::new(pose, &cam),
    }
}

fn run(args: Args) -> Result<()> {
    let params: BeliefParams = wire::stage::load_params(args.params.as_deref(), "belief")?;
    let db =
        Database::load(&args.db).with_context(|| format!("loading the database {}", args.db))?;
    let models = class_models(&db);
    let services = Services::new(&args.prefix)?;
    let registrations =
        Inbox::<Registration, RegistrationsHeader>::open(&services, &REGISTRATIONS)?;
    let segments = Inbox::<LabelledPoint, SegmentsHeader>::open(&services, &SEGMENTS)?;
    let out = Outbox::<HypothesisRecord, BeliefHeader>::open(&services, &BELIEF)?;
    let mut held: BTreeMap<u64, Segments> = BTreeMap::new();
    // The belief after each seq: a view updates the belief after the one before it.
    let mut after = wire::stage::StateStore::<Belief>::open(args.state.as_deref())?;
    while services.node.wait(Duration::ZERO).is_ok() {
        while let Some(s) = segments.next(Duration::ZERO)? {
            held.insert(
                s.user_header().stamp.seq,
                owned(s.user_header(), s.payload()),
            );
        }
        let Some(r) = registrations.next(Duration::from_millis(200))? else {
            continue;
        };
        let header = *r.user_header();
        let seq = header.stamp.seq;
        let candidates: Vec<Candidate> = r
            .payload()
            .iter()
            .filter(|x| (x.class_index as usize) < models.len())
            .map(|x| Candidate {
                class_index: x.class_index as usize,
                pose: x.pose.into(),
                error: x.fitness,
                symmetry_labels: x.symmetry_labels,
            })
            .collect();
        drop(r);
        // The segments of this seq were published before its registrations; wait a little if
        // they have not been read yet.
        wire::stage::wait_for_seq(&mut held, seq, Duration::from_secs(2), |held, wait| {
            if let Some(s) = segments.next(wait)? {
                held.insert(
                    s.user_header().stamp.seq,
                    owned(s.user_header(), s.payload()),
                );
            }
            Ok(())
        })?;
        let Some(seg) = held.remove(&seq) else {
            eprintln!("belief: no segments for seq {seq}; skipped");
            continue;
        };
        held.retain(|&k, _| k > seq);
        let mut belief = match after.latest_before(seq) {
            Some((_, b)) => b,
            None => Belief::spawn(&candidates, &models, &params),
        };
        if !candidates.is_empty() && !seg.target.is_empty() {
            let obs = Observation {
                target: &seg.target,
                obstacle_points: &seg.obstacles,
                primitives: &seg.primitives,
                table_points: &seg.table,
                table_z: seg.table_z,
                camera: seg.camera,
            };
            if let belief::UpdateOutcome::Rejected { why } = belief.update(&obs, &models, &params) {
                eprintln!("belief: seq {seq} not applied: {why}");
            }
        }
        let h = BeliefHeader {
            stamp: Stamp::new(seq, header.stamp.stamp_ns),
            mass: belief.mass() as f32,
            utility: belief.utility() as f32,
            step: belief.steps as u32,
            initial_count: belief.initial_count as u32,
        };
        let hyps = &belief.hypotheses;
        out.send(h, hyps.len(), |i| HypothesisRecord {
            class_index: hyps[i].class_index as u32,
            pose: WirePose2::from(hyps[i].pose),
            probability: hyps[i].p,
            last_weight: hyps[i].last_weight,
            prior_flags: hyps[i].prior_flags,
            asymmetric_seen: hyps[i].asymmetric_seen as u32,
            _pad: 0,
        })?;
        after.keep(seq, belief)?;
    }
    Ok(())
}
