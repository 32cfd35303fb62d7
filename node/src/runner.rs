//! The one loop of every stage process: arguments, parameters, services, one WaitSet over the
//! inputs, the schema check, pairing a second input by seq, the state per seq, sending, and
//! the exit on a signal. A stage binary only builds its stage and hands it to [`serve`].

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{Context as _, Result};
use clap::{Args, CommandFactory, FromArgMatches, Parser};
use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;
use pipeline::{Derived, Parts, Stage, StageParams};
use wire::messages::{Stamp, SCHEMA_VERSION};
use wire::stage::StateStore;
use wire::{ChannelId, Inbox, Outbox, Services, Stamped};
use world::Database;

use crate::channels::{self, Input, Output};
use crate::pairing::{Paired, Pairs};

/// A stage as a process: the channels it reads and writes, and how their plain messages make
/// its step's input and come from its output.
pub trait Wired: Stage {
    /// The input whose every message is one step.
    type First: Input + 'static;
    /// A second input of the same seq ([`channels::NoInput`] for none).
    type Second: Input + 'static;
    type Out: Output;

    fn input<'a, 'b: 'a>(
        first: &'a <Self::First as Input>::Plain<'b>,
        second: &'a <Self::Second as Input>::Plain<'static>,
    ) -> Self::Input<'a>;

    fn output(out: &Self::Output) -> &<Self::Out as Output>::Plain<'_>;
}

/// The flags every stage process takes (the launcher gives them).
#[derive(Args, Clone, Debug)]
pub struct NodeArgs {
    /// Prefix of the service names (one graph per prefix).
    #[arg(long, default_value = "vantage")]
    pub prefix: String,
    /// `builtin` or a database manifest TOML.
    #[arg(long, default_value = "builtin")]
    pub db: String,
    /// A TOML file of every stage's parameters ([pr2], [segmenter], [registrar], [belief],
    /// [planner], [rig]); defaults for whatever it leaves out.
    #[arg(long)]
    pub params: Option<PathBuf>,
    /// Keep the state after each seq here, for a restart after a crash.
    #[arg(long)]
    pub state: Option<PathBuf>,
}

#[derive(Parser)]
struct StageCli {
    #[command(flatten)]
    node: NodeArgs,
}

/// What a stage process starts from: its flags and the parameters they name.
pub struct Context {
    pub args: NodeArgs,
    pub params: StageParams,
}

impl Context {
    pub fn new(args: NodeArgs) -> Result<Self> {
        let params = pipeline::load_stage_params(args.params.as_deref())?;
        Ok(Self { args, params })
    }

    /// The database `--db` names and the derived `parts` this stage needs, from the cache of
    /// derived data (built and kept there when it is not sound; said on stderr).
    pub fn derived(&self, name: &str, parts: Parts) -> Result<(Database, Derived)> {
        let opened = cache::open(
            &cache::Location::from_env(),
            &self.args.db,
            &self.params,
            parts,
            &mut |m| eprintln!("{name}: {m}"),
        )
        .with_context(|| format!("loading the database {}", self.args.db))?;
        eprintln!("{name}: {}", opened.provenance);
        Ok((opened.db, opened.derived))
    }
}

/// The `main` of a stage process: parses the flags (`about` for `--help`), builds the context
/// and runs `body`; exit 0, or 1 with the chain of causes on stderr, said once.
pub fn main(
    name: &'static str,
    about: &'static str,
    body: impl FnOnce(&Context) -> Result<()>,
) -> ExitCode {
    crate::memory::keep_freed_memory();
    let matches = StageCli::command().name(name).about(about).get_matches();
    let cli = match StageCli::from_arg_matches(&matches) {
        Ok(cli) => cli,
        Err(e) => e.exit(),
    };
    wire::stage::exit_code(name, Context::new(cli.node).and_then(|ctx| body(&ctx)))
}

/// How long a first input waits for the second of its seq (published before it, so normally
/// there already).
const PATIENCE: Duration = Duration::from_secs(2);
/// The WaitSet's tick, at which a first input's patience is checked and the inputs drained
/// even without an event.
const TICK: Duration = Duration::from_millis(100);

/// The channel `C` is; a stage's first input and its output always are one.
fn channel<C: channels::Channel>() -> Result<ChannelId> {
    C::ID.context("a stage's first input and output are channels of the graph")
}

/// A message from a build that speaks another schema is skipped, and said so.
fn speaks_our_schema(stage: &str, channel: &str, stamp: &Stamp) -> bool {
    let ok = stamp.schema_version == SCHEMA_VERSION;
    if !ok {
        eprintln!(
            "{stage}: {channel} {} has schema version {}, this build speaks {SCHEMA_VERSION}; skipped",
            stamp.seq, stamp.schema_version
        );
    }
    ok
}

/// Runs `stage` on its inputs until SIGINT or SIGTERM.
pub fn serve<S: Wired>(ctx: &Context, stage: &S) -> Result<()> {
    let services = Services::new(&ctx.args.prefix)?;
    let first_spec = channel::<S::First>()?.spec();
    let first = Inbox::<
        <S::First as channels::Channel>::Payload,
        <S::First as channels::Channel>::Header,
    >::open(&services, first_spec)?;
    let second_spec = <S::Second as channels::Channel>::ID.map(ChannelId::spec);
    let second = second_spec
        .map(|spec| {
            Inbox::<
                <S::Second as channels::Channel>::Payload,
                <S::Second as channels::Channel>::Header,
            >::open(&services, spec)
        })
        .transpose()?;
    let second_name = second_spec.map_or("", |s| s.name);
    let out = Outbox::<
        <S::Out as channels::Channel>::Payload,
        <S::Out as channels::Channel>::Header,
    >::open(&services, channel::<S::Out>()?.spec())?;
    let mut states = StateStore::<S::State>::open(ctx.args.state.as_deref())?;

    let waitset = WaitSetBuilder::new()
        .create::<ipc::Service>()
        .map_err(|e| anyhow::anyhow!("cannot create a WaitSet: {e:?}"))?;
    let mut guards = vec![waitset
        .attach_notification(first.listener())
        .map_err(|e| anyhow::anyhow!("cannot attach {}: {e:?}", first_spec.name))?];
    if let Some(s) = &second {
        guards.push(
            waitset
                .attach_notification(s.listener())
                .map_err(|e| anyhow::anyhow!("cannot attach {second_name}: {e:?}"))?,
        );
    }
    // The tick checks a first input's patience, and picks up a sample whose event was missed.
    let _tick = waitset
        .attach_interval(TICK)
        .map_err(|e| anyhow::anyhow!("cannot attach a tick: {e:?}"))?;

    let mut pairs = Pairs::<
        (<S::First as Input>::Plain<'static>, u64),
        <S::Second as Input>::Plain<'static>,
    >::default();
    // What a stage with one input gets as its second (`()`); unused when it has two.
    let no_second =
        <S::Second as Input>::into_owned(<S::Second as Input>::decode(&Default::default(), &[]));
    loop {
        match waitset.wait_and_process_once(|_| CallbackProgression::Continue) {
            Ok(WaitSetRunResult::TerminationRequest | WaitSetRunResult::Interrupt) => return Ok(()),
            Ok(_) => {}
            Err(e) => anyhow::bail!("waiting for {}: {e:?}", first_spec.name),
        }
        if let Some(s) = &second {
            s.drain(|sample| {
                let stamp = sample.user_header().stamp();
                if speaks_our_schema(S::NAME, second_name, stamp) {
                    let plain =
                        <S::Second as Input>::decode(sample.user_header(), sample.payload());
                    pairs.second(stamp.seq, <S::Second as Input>::into_owned(plain));
                }
            })?;
        }
        let mut failed = None;
        first.drain(|sample| {
            let stamp = *sample.user_header().stamp();
            if failed.is_some() || !speaks_our_schema(S::NAME, first_spec.name, &stamp) {
                return;
            }
            let plain = <S::First as Input>::decode(sample.user_header(), sample.payload());
            if second.is_some() {
                let owned = <S::First as Input>::into_owned(plain);
                pairs.first(
                    stamp.seq,
                    (owned, stamp.stamp_ns),
                    Instant::now() + PATIENCE,
                );
            } else if let Err(e) = step(
                stage,
                &mut states,
                &out,
                stamp,
                S::input(&plain, &no_second),
            ) {
                failed = Some(e);
            }
        })?;
        if let Some(e) = failed {
            return Err(e);
        }
        pairs.settle(Instant::now(), |paired| match paired {
            Paired::Ready(seq, (first, stamp_ns), second) => step(
                stage,
                &mut states,
                &out,
                Stamp::new(seq, stamp_ns),
                S::input(&first, second),
            ),
            Paired::Lost(seq) => {
                eprintln!("{}: no {second_name} for seq {seq}; skipped", S::NAME);
                Ok(())
            }
        })?;
    }
}

/// One step of `seq` from the state after the newest seq before it; the output sent, the
/// state kept.
fn step<S: Wired>(
    stage: &S,
    states: &mut StateStore<S::State>,
    out: &Outbox<<S::Out as channels::Channel>::Payload, <S::Out as channels::Channel>::Header>,
    stamp: Stamp,
    input: S::Input<'_>,
) -> Result<()> {
    let seq = stamp.seq;
    let before = states.latest_before(seq).map(|(_, s)| s);
    let (output, after) = stage.step(seq, input, before.as_ref());
    if let Some(note) = S::note(&output) {
        eprintln!("{}: seq {seq}: {note}", S::NAME);
    }
    channels::send::<S::Out>(out, S::output(&output), Stamp::new(seq, stamp.stamp_ns))?;
    states.keep(seq, after)?;
    Ok(())
}
