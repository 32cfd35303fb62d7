//! The `segmenter` process: `vantage/scan` in, `vantage/segments` out.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::Result;
use clap::Parser;
use cloud::Point;
use segmenter::{segment, SegmentError, SegmenterInput, SegmenterParams, Segments};
use wire::messages::{
    as_points, LabelledPoint, ScanHeader, SegmentStatus, SegmentsHeader, WirePoint,
    LABEL_OBSTACLE_BASE, LABEL_TABLE, LABEL_TARGET, MAX_PRIMITIVES, SCHEMA_VERSION,
};
use wire::services::{SCAN, SEGMENTS};
use wire::{Inbox, Outbox, Services};

#[derive(Parser)]
#[command(about = "Segments each scan into table, target and obstacles")]
struct Args {
    /// Prefix of the service names (one graph per prefix).
    #[arg(long, default_value = "vantage")]
    prefix: String,
    /// A TOML file of SegmenterParams; defaults for whatever it leaves out.
    #[arg(long)]
    params: Option<PathBuf>,
}

fn main() -> ExitCode {
    wire::stage::exit_code("segmenter", run(Args::parse()))
}

fn run(args: Args) -> Result<()> {
    let params: SegmenterParams = wire::stage::load_params(args.params.as_deref(), "segmenter")?;
    let services = Services::new(&args.prefix)?;
    let scans = Inbox::<WirePoint, ScanHeader>::open(&services, &SCAN)?;
    let segments = Outbox::<LabelledPoint, SegmentsHeader>::open(&services, &SEGMENTS)?;
    // Until SIGINT or SIGTERM: iceoryx2's node reports the termination request.
    while services.node.wait(Duration::ZERO).is_ok() {
        let Some(scan) = scans.next(Duration::from_millis(200))? else {
            continue;
        };
        let header = *scan.user_header();
        let (out_header, labelled) = if header.stamp.schema_version != SCHEMA_VERSION {
            eprintln!(
                "segmenter: scan {} has schema version {}, this build speaks {SCHEMA_VERSION}; skipped",
                header.stamp.seq, header.stamp.schema_version
            );
            (
                status_header(&header, SegmentStatus::SchemaMismatch),
                Vec::new(),
            )
        } else {
            let points = as_points(scan.payload());
            let t = header.sensor_pose.translation;
            let input = SegmenterInput {
                points,
                sensor: Point::new(t[0], t[1], t[2]),
                hint: Point::from(header.target_hint),
            };
            match segment(&input, &params) {
                Ok(seg) => to_message(&header, &seg, points),
                Err(e) => (status_header(&header, status_of(&e)), Vec::new()),
            }
        };
        drop(scan);
        segments.send(out_header, labelled.len(), |i| labelled[i])?;
    }
    Ok(())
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

fn status_header(scan: &ScanHeader, status: SegmentStatus) -> SegmentsHeader {
    SegmentsHeader {
        stamp: wire::messages::Stamp::new(scan.stamp.seq, scan.stamp.stamp_ns),
        sensor_pose: scan.sensor_pose,
        robot_theta: scan.robot_theta,
        robot_torso: scan.robot_torso,
        status: status as u32,
        ..Default::default()
    }
}

fn to_message(
    scan: &ScanHeader,
    seg: &Segments,
    points: &[Point],
) -> (SegmentsHeader, Vec<LabelledPoint>) {
    let mut header = status_header(scan, SegmentStatus::Ok);
    let n = seg.table.normal;
    header.table_plane = [n.x, n.y, n.z, seg.table.d];
    if seg.obstacles.len() > MAX_PRIMITIVES {
        eprintln!(
            "segmenter: {} obstacles, the message carries {MAX_PRIMITIVES} primitives; the rest are labelled without one",
            seg.obstacles.len()
        );
    }
    for (slot, ob) in header.primitives.iter_mut().zip(&seg.obstacles) {
        *slot = ob.primitive.into();
    }
    header.primitive_count = seg.obstacles.len().min(MAX_PRIMITIVES) as u32;
    let label = |p: Point, label: u32| LabelledPoint {
        point: WirePoint(p),
        label,
    };
    let mut out: Vec<LabelledPoint> = seg
        .target
        .iter()
        .map(|&i| label(points[i], LABEL_TARGET))
        .collect();
    for (k, ob) in seg.obstacles.iter().enumerate() {
        out.extend(
            ob.indices
                .iter()
                .map(|&i| label(points[i], LABEL_OBSTACLE_BASE + k as u32)),
        );
    }
    out.extend(seg.table_points.iter().map(|&p| label(p, LABEL_TABLE)));
    (header, out)
}
