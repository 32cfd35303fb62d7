//! `vantage db`: the cache of what is derived from a database and the parameters (templates,
//! class models, the planner's views) — build it, or say what it holds.

use std::path::PathBuf;

use anyhow::{Context, Result};
use cache::Location;
use clap::{Args, Subcommand};

#[derive(Subcommand)]
pub enum DbCommand {
    /// Build the derived data anew and keep it in the cache (what the first run would do).
    Build(DbArgs),
    /// The cache for a database and parameters: where, whether it is there and sound, what it
    /// holds and what each part took to build.
    Info(DbArgs),
}

#[derive(Args)]
pub struct DbArgs {
    /// `builtin` or a database manifest TOML.
    #[arg(long, default_value = "builtin")]
    pub db: String,
    /// The stage parameters TOML the runs will use (those that shape the parts enter the key).
    #[arg(long)]
    pub params: Option<PathBuf>,
}

pub fn db(command: DbCommand) -> Result<()> {
    let location = Location::from_env();
    match command {
        DbCommand::Build(args) => {
            let params = pipeline::load_stage_params(args.params.as_deref())?;
            let built = cache::rebuild(&location, &args.db, &params, &mut |m| eprintln!("{m}"))
                .with_context(|| format!("building the derived data of {}", args.db))?;
            println!(
                "built the derived data of {} (key {}): {}, {:.1} MiB",
                args.db,
                built.key,
                built.path.display(),
                mib(built.bytes)
            );
            print!("{}", describe(&built.header));
            print_classes(&location, &args.db, &params)?;
        }
        DbCommand::Info(args) => {
            let params = pipeline::load_stage_params(args.params.as_deref())?;
            let seen = cache::inspect(&location, &args.db, &params)
                .with_context(|| format!("loading the database {}", args.db))?;
            println!(
                "database {} with these parameters: key {}",
                args.db, seen.key
            );
            match (&seen.path, &seen.state) {
                (Some(path), Ok((header, bytes))) => {
                    println!(
                        "cache {} ({:.1} MiB): sound, every part read back and checked in {:.0} ms",
                        path.display(),
                        mib(*bytes),
                        seen.read_ms
                    );
                    print!("{}", describe(header));
                    print_classes(&location, &args.db, &params)?;
                }
                (Some(path), Err(why)) => {
                    println!("cache {}: not usable — {why}", path.display());
                    // A mesh the database cannot use is said now, not at the next run.
                    launcher::open::database(&args.db)?;
                    println!("the next run builds it; `vantage db build` builds it now");
                }
                (None, _) => println!("the cache is off (VANTAGE_CACHE=off)"),
            }
        }
    }
    Ok(())
}

/// What a user must check of each class before trusting a run: its size as the stages see it
/// (after `up` and `scale`), whether a revolve axis was found and how much of the surface it
/// explains, and the grasps it has. A round cup "asymmetric" here keeps its yaw open forever.
fn print_classes(location: &Location, spec: &str, params: &pipeline::StageParams) -> Result<()> {
    let opened = cache::open(location, spec, params, pipeline::Parts::NONE, &mut |m| {
        eprintln!("{m}")
    })
    .with_context(|| format!("loading the database {spec}"))?;
    println!("  class                 across mm  height mm  points  revolve axis (x, y) mm   symmetric  grasps");
    for o in &opened.db.objects {
        let symmetric = o
            .labels
            .iter()
            .filter(|&&l| l == world::symmetry::REVOLVE)
            .count() as f64
            / o.labels.len().max(1) as f64;
        let axis = o.axis.map_or("none".to_string(), |a| {
            format!("({:+.1}, {:+.1})", a[0] * 1000.0, a[1] * 1000.0)
        });
        let across = cloud::bounds(&o.points)
            .map_or(0.0, |(lo, hi)| (hi.x - lo.x).max(hi.y - lo.y) * 1000.0);
        println!(
            "  {:<20} {:>10.0} {:>10.0} {:>7}  {:<22} {:>9.0}% {:>7}",
            o.name,
            across,
            o.height() * 1000.0,
            o.points.len(),
            axis,
            100.0 * symmetric,
            o.grasps.len()
        );
    }
    Ok(())
}

fn mib(bytes: u64) -> f64 {
    bytes as f64 / (1024.0 * 1024.0)
}

fn describe(h: &cache::Header) -> String {
    let mut out = format!(
        "  built {} from {}, code {}\n  classes: {}\n",
        utc(h.built_at),
        h.database,
        h.code,
        h.classes.join(", ")
    );
    for s in &h.sections {
        let took = h
            .build_ms
            .iter()
            .find(|(name, _)| *name == s.name)
            .map_or(String::new(), |(_, ms)| format!(", built in {ms:.0} ms"));
        out.push_str(&format!("  {:<10} {:>8.1} MiB{took}\n", s.name, mib(s.len)));
    }
    out
}

/// Seconds since the Unix epoch as a UTC date and time (the civil calendar from days, after
/// Howard Hinnant's `civil_from_days`).
fn utc(secs: u64) -> String {
    let days = (secs / 86_400) as i64;
    let rest = secs % 86_400;
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02} {:02}:{:02}:{:02} UTC",
        rest / 3600,
        rest % 3600 / 60,
        rest % 60
    )
}

#[cfg(test)]
mod tests {
    #[test]
    fn utc_dates() {
        assert_eq!(super::utc(0), "1970-01-01 00:00:00 UTC");
        assert_eq!(super::utc(951_825_600), "2000-02-29 12:00:00 UTC");
        assert_eq!(super::utc(1_797_472_908), "2026-12-17 02:01:48 UTC");
    }
}
