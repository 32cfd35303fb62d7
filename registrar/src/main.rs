//! The `registrar` process: `vantage/segments` in, `vantage/registrations` out.
//!
//! The first segments of a run get SAC-IA + ICP for every class; later ones ICP from the
//! previous poses. A message whose seq does not follow the last one starts a new run.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::{Context, Result};
use clap::Parser;
use cloud::Point;
use registrar::{ClassFit, Registrar, RegistrarParams, Target};
use wire::messages::{
    LabelledPoint, Registration, RegistrationsHeader, SegmentStatus, SegmentsHeader, Stamp,
    WirePose2, LABEL_TARGET, SCHEMA_VERSION,
};
use wire::services::{REGISTRATIONS, SEGMENTS};
use wire::{Inbox, Outbox, Services};
use world::Database;

#[derive(Parser)]
#[command(about = "Registers every database class to the target segment")]
struct Args {
    #[arg(long, default_value = "vantage")]
    prefix: String,
    /// `builtin` or a database manifest TOML.
    #[arg(long, default_value = "builtin")]
    db: String,
    /// A TOML file of RegistrarParams; defaults for whatever it leaves out.
    #[arg(long)]
    params: Option<PathBuf>,
    /// Keep the fits after each view here, for a restart after a crash.
    #[arg(long)]
    state: Option<PathBuf>,
}

fn main() -> ExitCode {
    wire::stage::exit_code("registrar", run(Args::parse()))
}

fn run(args: Args) -> Result<()> {
    let params: RegistrarParams = wire::stage::load_params(args.params.as_deref(), "registrar")?;
    let db =
        Database::load(&args.db).with_context(|| format!("loading the database {}", args.db))?;
    let registrar = Registrar::new(&db, params);
    let services = Services::new(&args.prefix)?;
    let segments = Inbox::<LabelledPoint, SegmentsHeader>::open(&services, &SEGMENTS)?;
    let out = Outbox::<Registration, RegistrationsHeader>::open(&services, &REGISTRATIONS)?;
    // The fits after each seq: a view refines the fits after the one before it.
    let mut fits_after = wire::stage::StateStore::<Vec<ClassFit>>::open(args.state.as_deref())?;
    while services.node.wait(Duration::ZERO).is_ok() {
        let Some(sample) = segments.next(Duration::from_millis(200))? else {
            continue;
        };
        let h = *sample.user_header();
        let header = RegistrationsHeader {
            stamp: Stamp::new(h.stamp.seq, h.stamp.stamp_ns),
        };
        let seq = h.stamp.seq;
        let previous = fits_after.latest_before(seq).map(|(_, f)| f);
        if h.stamp.schema_version != SCHEMA_VERSION || h.status != SegmentStatus::Ok as u32 {
            // Nothing to register: say so with an empty message, keep the previous fits for
            // the next view of the same run (the closed loop in one process does the same).
            drop(sample);
            out.send(header, 0, |_| Registration::default())?;
            if let Some(prev) = previous {
                fits_after.keep(seq, prev)?;
            }
            continue;
        }
        let points: Vec<Point> = sample
            .payload()
            .iter()
            .filter(|l| l.label == LABEL_TARGET)
            .map(|l| l.point.0)
            .collect();
        drop(sample);
        let table_z = h.table_z_under(&points);
        let t = h.sensor_pose.translation;
        let target = Target {
            points: &points,
            sensor: Point::new(t[0], t[1], t[2]),
            table_z,
        };
        let fits = match &previous {
            Some(prev) => registrar.refine(&target, prev),
            None => registrar.register(&target),
        };
        out.send(header, fits.len(), |i| to_wire(&fits[i]))?;
        fits_after.keep(seq, fits)?;
    }
    Ok(())
}

fn to_wire(f: &ClassFit) -> Registration {
    Registration {
        class_index: f.class_index as u32,
        pose: WirePose2::from(f.pose),
        fitness: f.fitness.error,
        correspondences: f.fitness.correspondences as u32,
        symmetry_labels: f.fitness.symmetry_labels,
    }
}
