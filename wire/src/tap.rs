//! Every service of a graph read at once, each sample copied out of shared memory as a
//! [`LogMessage`]: what the recorder logs, the launcher watches and replay collects.

use std::fmt::Debug;

use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::*;

use crate::log::{LogMessage, Owned};
use crate::messages::{
    BeliefHeader, CommandHeader, HypothesisRecord, LabelledPoint, Registration,
    RegistrationsHeader, ScanHeader, SegmentsHeader, WirePoint,
};
use crate::services::ServiceError;
use crate::{ChannelId, Inbox, Services};

/// A subscriber on each of the five services (or on some of them).
pub struct Tap {
    scans: Option<Inbox<WirePoint, ScanHeader>>,
    segments: Option<Inbox<LabelledPoint, SegmentsHeader>>,
    registrations: Option<Inbox<Registration, RegistrationsHeader>>,
    beliefs: Option<Inbox<HypothesisRecord, BeliefHeader>>,
    commands: Option<Inbox<u8, CommandHeader>>,
    /// Whether to copy the clouds' points too (the recorder, replay) or their headers only (a
    /// watcher: a scan's 300k points are 3.6 MB a message it would only drop).
    clouds: Clouds,
    /// [`Tap::watch`] leaves what arrives in shared memory until a command comes, or this long
    /// after the first sample it left (see [`Tap::holding_until_command`]).
    hold: Option<std::time::Duration>,
}

/// Whether a [`Tap`] copies the points of the scans and segments, or their headers only.
enum Clouds {
    Always,
    Never,
    /// As this says of the channel at the moment its sample is taken (a live view copies the
    /// points of a cloud only while some client is subscribed to it).
    While(Box<dyn Fn(ChannelId) -> bool + Send + Sync>),
}

impl Clouds {
    fn copy(&self, channel: ChannelId) -> bool {
        match self {
            Clouds::Always => true,
            Clouds::Never => false,
            Clouds::While(wanted) => wanted(channel),
        }
    }
}

fn receive_into<T, H>(
    inbox: &Option<Inbox<T, H>>,
    payload: bool,
    each: &mut impl FnMut(LogMessage),
    wrap: impl Fn(Owned<H, T>) -> LogMessage,
) -> Result<(), ServiceError>
where
    T: Debug + Clone + ZeroCopySend + 'static,
    H: Debug + Copy + Default + ZeroCopySend + 'static,
{
    match inbox {
        Some(inbox) => inbox.receive_all(|s| {
            each(wrap(Owned {
                header: *s.user_header(),
                payload: if payload {
                    s.payload().to_vec()
                } else {
                    Vec::new()
                },
            }))
        }),
        None => Ok(()),
    }
}

impl Tap {
    /// Subscribes to every channel.
    pub fn open(services: &Services) -> Result<Self, ServiceError> {
        Self::open_some(services, &ChannelId::ALL)
    }

    /// Subscribes to every channel, keeping of the scans and segments their headers only.
    pub fn open_headers_of_clouds(services: &Services) -> Result<Self, ServiceError> {
        Ok(Self {
            clouds: Clouds::Never,
            ..Self::open(services)?
        })
    }

    /// This tap, copying the points of a scan or segments sample only when `wanted` says so of
    /// its channel as the sample is taken, else its header alone (its payload then empty). A
    /// live view with no client subscribed to a cloud then costs no copy of it.
    pub fn copying_clouds_while(
        self,
        wanted: impl Fn(ChannelId) -> bool + Send + Sync + 'static,
    ) -> Self {
        Self {
            clouds: Clouds::While(Box::new(wanted)),
            ..self
        }
    }

    /// Subscribes to `channels` only.
    pub fn open_some(services: &Services, channels: &[ChannelId]) -> Result<Self, ServiceError> {
        let open = |c: ChannelId| channels.contains(&c).then_some(c.spec());
        Ok(Self {
            scans: open(ChannelId::Scan)
                .map(|s| Inbox::open(services, s))
                .transpose()?,
            segments: open(ChannelId::Segments)
                .map(|s| Inbox::open(services, s))
                .transpose()?,
            registrations: open(ChannelId::Registrations)
                .map(|s| Inbox::open(services, s))
                .transpose()?,
            beliefs: open(ChannelId::Belief)
                .map(|s| Inbox::open(services, s))
                .transpose()?,
            commands: open(ChannelId::Command)
                .map(|s| Inbox::open(services, s))
                .transpose()?,
            clouds: Clouds::Always,
            hold: None,
        })
    }

    /// This tap, its [`watch`](Self::watch) copying an observation's samples out only once its
    /// command has come (or `at_most` after the first of them came, for a cycle that stalls):
    /// copying a scan of megabytes as it arrives shares the two cores and the memory bus with
    /// the segmenter that starts on it (a live view's bridge added 4–5 % to the decision cycle
    /// with no client subscribed). The samples wait in the services' shared memory, up to each
    /// subscriber's buffer (two samples: one cycle's wait fits).
    pub fn holding_until_command(self, at_most: std::time::Duration) -> Self {
        Self {
            hold: Some(at_most),
            ..self
        }
    }

    /// Consumes every service's "ready" events without taking the samples: whether a command
    /// was announced, and whether anything was.
    fn take_events(&self) -> Result<(bool, bool), ServiceError> {
        fn took<T, H>(inbox: &Option<Inbox<T, H>>) -> Result<bool, ServiceError>
        where
            T: Debug + Clone + ZeroCopySend + 'static,
            H: Debug + Copy + Default + ZeroCopySend + 'static,
        {
            inbox.as_ref().map_or(Ok(false), Inbox::take_events)
        }
        let command = took(&self.commands)?;
        let mut any = command;
        any |= took(&self.scans)?;
        any |= took(&self.segments)?;
        any |= took(&self.registrations)?;
        any |= took(&self.beliefs)?;
        Ok((command, any))
    }

    /// The "ready" events of the services it reads, to attach to a WaitSet.
    pub fn listeners(&self) -> Vec<&Listener<ipc::Service>> {
        let mut v = Vec::new();
        v.extend(self.scans.as_ref().map(Inbox::listener));
        v.extend(self.segments.as_ref().map(Inbox::listener));
        v.extend(self.registrations.as_ref().map(Inbox::listener));
        v.extend(self.beliefs.as_ref().map(Inbox::listener));
        v.extend(self.commands.as_ref().map(Inbox::listener));
        v
    }

    /// Every sample waiting now, copied, in pipeline order of the services.
    pub fn drain(&self, each: impl FnMut(LogMessage)) -> Result<(), ServiceError> {
        self.take_events()?;
        self.receive_all(each)
    }

    /// [`drain`](Self::drain) without consuming the events (taken already).
    fn receive_all(&self, mut each: impl FnMut(LogMessage)) -> Result<(), ServiceError> {
        let scans = self.clouds.copy(ChannelId::Scan);
        receive_into(&self.scans, scans, &mut each, LogMessage::Scan)?;
        let segments = self.clouds.copy(ChannelId::Segments);
        receive_into(&self.segments, segments, &mut each, LogMessage::Segments)?;
        receive_into(
            &self.registrations,
            true,
            &mut each,
            LogMessage::Registrations,
        )?;
        receive_into(&self.beliefs, true, &mut each, LogMessage::Belief)?;
        receive_into(&self.commands, true, &mut each, LogMessage::Command)
    }
}

/// Why [`Tap::watch`] returned.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Ended {
    /// The callback asked to stop.
    Stopped,
    /// SIGINT or SIGTERM.
    Signal,
}

impl Tap {
    /// Waits on every service it reads (a WaitSet, no polling) and on a `tick`; at each wake,
    /// hands what arrived (nothing, on a tick) to `on_wake`, until it breaks or a termination
    /// signal comes.
    pub fn watch(
        &self,
        tick: std::time::Duration,
        mut on_wake: impl FnMut(Vec<LogMessage>) -> std::ops::ControlFlow<()>,
    ) -> Result<Ended, ServiceError> {
        use iceoryx2::waitset::WaitSetRunResult;
        let err = |what: String| ServiceError {
            service: "waitset".into(),
            what,
        };
        let waitset = WaitSetBuilder::new()
            .create::<ipc::Service>()
            .map_err(|e| err(format!("cannot create: {e:?}")))?;
        let _guards = self
            .listeners()
            .into_iter()
            .map(|l| waitset.attach_notification(l))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| err(format!("cannot attach a service: {e:?}")))?;
        // A hold is timed by the tick too.
        let tick = self.hold.map_or(tick, |hold| tick.min(hold));
        let _tick = waitset
            .attach_interval(tick)
            .map_err(|e| err(format!("cannot attach a tick: {e:?}")))?;
        // When the first sample left in shared memory was announced (with a hold).
        let mut held_since: Option<std::time::Instant> = None;
        loop {
            // Which attachment woke us does not matter: every service is drained after.
            match waitset.wait_and_process_once(|_| CallbackProgression::Continue) {
                Ok(WaitSetRunResult::TerminationRequest | WaitSetRunResult::Interrupt) => {
                    // What a hold left in shared memory is handed over before the end.
                    if self.hold.is_some() {
                        let mut got = Vec::new();
                        self.drain(|m| got.push(m))?;
                        let _ = on_wake(got);
                    }
                    return Ok(Ended::Signal);
                }
                Ok(_) => {}
                Err(e) => return Err(err(format!("wait: {e:?}"))),
            }
            let mut got = Vec::new();
            match self.hold {
                None => self.drain(|m| got.push(m))?,
                Some(at_most) => {
                    let (command, any) = self.take_events()?;
                    if any {
                        held_since.get_or_insert_with(std::time::Instant::now);
                    }
                    if command || held_since.is_some_and(|t| t.elapsed() >= at_most) {
                        held_since = None;
                        self.receive_all(|m| got.push(m))?;
                    }
                }
            }
            if on_wake(got).is_break() {
                return Ok(Ended::Stopped);
            }
        }
    }

    /// Waits up to `timeout` for the first service it reads to announce a sample (a tap of one
    /// service, as replay uses; several are waited on with a WaitSet over `listeners`).
    pub fn wait(&self, timeout: std::time::Duration) -> Result<(), ServiceError> {
        if let Some(i) = &self.scans {
            return i.wait(timeout);
        }
        if let Some(i) = &self.segments {
            return i.wait(timeout);
        }
        if let Some(i) = &self.registrations {
            return i.wait(timeout);
        }
        if let Some(i) = &self.beliefs {
            return i.wait(timeout);
        }
        match &self.commands {
            Some(i) => i.wait(timeout),
            None => Ok(()),
        }
    }
}

/// Per channel: messages received, dropped because a bounded queue was full, and missed (a
/// gap in seq: a sample never seen). Whoever copies the graph's messages out (the recorder, the
/// bridge) counts with it and says what it lost.
#[derive(Clone, Debug, Default)]
pub struct Counts {
    pub received: [u64; ChannelId::ALL.len()],
    pub dropped: [u64; ChannelId::ALL.len()],
    pub missed: [u64; ChannelId::ALL.len()],
    last_seq: [u64; ChannelId::ALL.len()],
}

impl Counts {
    /// Counts `m` as received (and any seqs it skipped as missed).
    pub fn receive(&mut self, m: &LogMessage) {
        let k = m.channel().index();
        let seq = m.stamp().seq;
        self.received[k] += 1;
        if self.last_seq[k] != 0 && seq > self.last_seq[k] + 1 {
            self.missed[k] += seq - self.last_seq[k] - 1;
        }
        self.last_seq[k] = self.last_seq[k].max(seq);
    }

    /// As `NAME.received`, `NAME.dropped`, `NAME.missed` per channel (the log's metadata).
    pub fn metadata(&self) -> std::collections::BTreeMap<String, String> {
        let mut m = std::collections::BTreeMap::new();
        for (i, s) in ChannelId::ALL.iter().map(|c| c.name()).enumerate() {
            m.insert(format!("{s}.received"), self.received[i].to_string());
            m.insert(format!("{s}.dropped"), self.dropped[i].to_string());
            m.insert(format!("{s}.missed"), self.missed[i].to_string());
        }
        m
    }

    pub fn any_lost(&self) -> bool {
        self.dropped.iter().chain(&self.missed).any(|&n| n > 0)
    }

    /// One line for a person: `scan 12 (dropped 0, missed 0), …`, and a warning when any was lost.
    pub fn line(&self) -> String {
        let each: Vec<String> = ChannelId::ALL
            .iter()
            .map(|c| (c.index(), c.name()))
            .map(|(i, s)| {
                format!(
                    "{s} {} (dropped {}, missed {})",
                    self.received[i], self.dropped[i], self.missed[i]
                )
            })
            .collect();
        let lost = if self.any_lost() {
            " — MESSAGES LOST"
        } else {
            ""
        };
        format!("{}{lost}", each.join(", "))
    }
}

/// What [`relay`] did: the worker's result, the counts, and how the watch ended.
pub struct Relayed<W> {
    pub worker: std::thread::Result<W>,
    pub counts: Counts,
    pub watched: Result<Ended, ServiceError>,
}

/// Every message of the tap, stamped with the monotonic time it was copied out, handed to
/// `worker` on its own thread through a queue of `queue` messages, until SIGINT or SIGTERM:
/// the pipeline never waits for the worker (a full queue drops the message and counts it).
/// The worker ends when the queue closes; if it ends first (an error), the relay stops.
pub fn relay<W: Send + 'static>(
    tap: &Tap,
    queue: usize,
    tick: std::time::Duration,
    worker: impl FnOnce(std::sync::mpsc::Receiver<(u64, LogMessage)>) -> W + Send + 'static,
) -> Relayed<W> {
    use std::sync::mpsc::{sync_channel, TrySendError};
    let (tx, rx) = sync_channel::<(u64, LogMessage)>(queue.max(1));
    let working = std::thread::spawn(move || worker(rx));
    let mut counts = Counts::default();
    let watched = tap.watch(tick, |messages| {
        for m in messages {
            counts.receive(&m);
            let k = m.channel().index();
            match tx.try_send((crate::services::monotonic_ns(), m)) {
                Ok(()) => {}
                Err(TrySendError::Full(_)) => counts.dropped[k] += 1,
                // The worker ended (a write failed, it panicked): what comes is lost, so the
                // relay ends too and the caller reports the worker's error.
                Err(TrySendError::Disconnected(_)) => {
                    counts.dropped[k] += 1;
                    return std::ops::ControlFlow::Break(());
                }
            }
        }
        std::ops::ControlFlow::Continue(())
    });
    drop(tx);
    Relayed {
        worker: working.join(),
        counts,
        watched,
    }
}
