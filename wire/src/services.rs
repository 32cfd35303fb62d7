//! Service names and sizes: every service is opened through here so that the memory each
//! publisher preallocates stays bounded and known.

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory;
use std::fmt::Debug;

/// Error opening a service or port, with the service named.
#[derive(Debug, thiserror::Error)]
#[error("iceoryx2 service {service}: {what}")]
pub struct ServiceError {
    pub service: String,
    pub what: String,
}

/// The sizing of one publish-subscribe service.
#[derive(Clone, Debug)]
pub struct ServiceSpec {
    /// Name below the prefix, e.g. "scan".
    pub name: &'static str,
    /// Payload elements the publisher's first segment holds; it grows by powers of two.
    pub initial_slice_len: usize,
    /// The stages that read it, plus the recorder, the bridge and the launcher.
    pub max_subscribers: usize,
    /// Samples a subscriber may hold unread; the pipeline runs in lockstep, so two suffice.
    /// A subscriber holds at most one sample at a time (every reader copies what it keeps).
    pub buffer: usize,
}

/// One scan of the 640 × 480 camera at most.
pub const SCAN_POINTS: usize = 640 * 480;

pub const SCAN: ServiceSpec = ServiceSpec {
    name: "scan",
    initial_slice_len: SCAN_POINTS,
    max_subscribers: 4,
    buffer: 2,
};
pub const SEGMENTS: ServiceSpec = ServiceSpec {
    name: "segments",
    initial_slice_len: SCAN_POINTS,
    // registrar, belief, planner, recorder, bridge, launcher.
    max_subscribers: 6,
    buffer: 2,
};
pub const REGISTRATIONS: ServiceSpec = ServiceSpec {
    name: "registrations",
    initial_slice_len: 64,
    max_subscribers: 4,
    buffer: 2,
};
pub const BELIEF: ServiceSpec = ServiceSpec {
    name: "belief",
    initial_slice_len: 256,
    max_subscribers: 4,
    buffer: 2,
};
pub const COMMAND: ServiceSpec = ServiceSpec {
    name: "command",
    initial_slice_len: 256,
    max_subscribers: 4,
    buffer: 2,
};

/// The services of one graph, under a prefix ("vantage" by default; tests use their own so
/// that they never meet another run's).
pub struct Services {
    pub prefix: String,
    pub node: Node<ipc::Service>,
}

pub type Pub<T, H> = Publisher<ipc::Service, [T], H>;
pub type Sub<T, H> = Subscriber<ipc::Service, [T], H>;

impl Services {
    pub fn new(prefix: &str) -> Result<Self, ServiceError> {
        // iceoryx2 warns on every start that it found no config file; the defaults are meant.
        set_log_level_from_env_or(LogLevel::Error);
        let node = NodeBuilder::new()
            .create::<ipc::Service>()
            .map_err(|e| ServiceError {
                service: prefix.into(),
                what: format!("cannot create a node: {e:?}"),
            })?;
        Ok(Self {
            prefix: prefix.to_string(),
            node,
        })
    }

    pub fn full_name(&self, spec: &ServiceSpec) -> String {
        format!("{}/{}", self.prefix, spec.name)
    }

    /// The service itself, opened or created with the sizes of `spec`.
    pub fn factory<T, H>(
        &self,
        spec: &ServiceSpec,
    ) -> Result<PortFactory<ipc::Service, [T], H>, ServiceError>
    where
        T: Debug + ZeroCopySend + 'static,
        H: Debug + ZeroCopySend + 'static,
    {
        let full = self.full_name(spec);
        let err = |what: String| ServiceError {
            service: full.clone(),
            what,
        };
        let name: ServiceName = full
            .as_str()
            .try_into()
            .map_err(|e| err(format!("bad name: {e:?}")))?;
        self.node
            .service_builder(&name)
            .publish_subscribe::<[T]>()
            .user_header::<H>()
            .max_publishers(1)
            .max_subscribers(spec.max_subscribers)
            .subscriber_max_buffer_size(spec.buffer)
            .subscriber_max_borrowed_samples(1)
            .history_size(0)
            .open_or_create()
            .map_err(|e| err(format!("cannot open or create: {e:?}")))
    }

    /// How many subscribers the service has now: a launcher waits for its whole graph to
    /// listen before the first message (history is 0: a late reader misses it).
    pub fn subscriber_count<T, H>(&self, spec: &ServiceSpec) -> Result<usize, ServiceError>
    where
        T: Debug + ZeroCopySend + 'static,
        H: Debug + ZeroCopySend + 'static,
    {
        use iceoryx2::prelude::PortFactory as _;
        Ok(self
            .factory::<T, H>(spec)?
            .dynamic_config()
            .number_of_subscribers())
    }

    pub fn publisher<T, H>(&self, spec: &ServiceSpec) -> Result<Pub<T, H>, ServiceError>
    where
        T: Debug + ZeroCopySend + 'static,
        H: Debug + ZeroCopySend + Default + 'static,
    {
        self.publisher_on(&self.factory::<T, H>(spec)?, spec)
    }

    /// A publisher on an already opened service, sized by `spec`.
    pub fn publisher_on<T, H>(
        &self,
        factory: &PortFactory<ipc::Service, [T], H>,
        spec: &ServiceSpec,
    ) -> Result<Pub<T, H>, ServiceError>
    where
        T: Debug + ZeroCopySend + 'static,
        H: Debug + ZeroCopySend + Default + 'static,
    {
        factory
            .publisher_builder()
            .initial_max_slice_len(spec.initial_slice_len)
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            .max_loaned_samples(1)
            .create()
            .map_err(|e| ServiceError {
                service: self.full_name(spec),
                what: format!("cannot create a publisher: {e:?}"),
            })
    }

    pub fn subscriber<T, H>(&self, spec: &ServiceSpec) -> Result<Sub<T, H>, ServiceError>
    where
        T: Debug + ZeroCopySend + 'static,
        H: Debug + ZeroCopySend + Default + 'static,
    {
        self.factory::<T, H>(spec)?
            .subscriber_builder()
            .create()
            .map_err(|e| ServiceError {
                service: self.full_name(spec),
                what: format!("cannot create a subscriber: {e:?}"),
            })
    }

    /// An event service beside a data service, to wake a waiting process without polling.
    pub fn event(
        &self,
        name: &str,
    ) -> Result<iceoryx2::service::port_factory::event::PortFactory<ipc::Service>, ServiceError>
    {
        let full = format!("{}/{}", self.prefix, name);
        let err = |what: String| ServiceError {
            service: full.clone(),
            what,
        };
        let sname: ServiceName = full
            .as_str()
            .try_into()
            .map_err(|e| err(format!("bad name: {e:?}")))?;
        self.node
            .service_builder(&sname)
            .event()
            .open_or_create()
            .map_err(|e| err(format!("{e:?}")))
    }
}

/// Removes what processes that died without cleaning up left behind (their nodes, ports and
/// shared memory), as a launcher does before it starts a graph. Returns how many dead nodes
/// were cleaned; a node that cannot be cleaned (another user's) is left alone.
pub fn remove_stale_resources() -> Result<usize, ServiceError> {
    set_log_level_from_env_or(LogLevel::Error);
    let mut cleaned = 0;
    Node::<ipc::Service>::list(Config::global_config(), |state| {
        if let NodeState::Dead(view) = state {
            if view.try_remove_stale_resources().is_ok() {
                cleaned += 1;
            }
        }
        CallbackProgression::Continue
    })
    .map_err(|e| ServiceError {
        service: "node list".into(),
        what: format!("{e:?}"),
    })?;
    Ok(cleaned)
}

/// Monotonic clock in ns (CLOCK_MONOTONIC, shared by every process on the machine), for
/// `publish_ns` and hand-off latency.
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes one timespec through the pointer it is given.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}
