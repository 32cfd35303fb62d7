//! A stage's inputs and outputs: a subscriber woken by its service's "ready" event (no busy
//! loop), and a publisher that stamps `publish_ns`, sends, and rings that event.

use std::fmt::Debug;
use std::time::Duration;

use iceoryx2::port::listener::{Listener, ListenerWaitError};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::prelude::*;
use iceoryx2::sample::Sample;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;

use crate::messages::{
    BeliefHeader, CommandHeader, RegistrationsHeader, ScanHeader, SegmentsHeader, Stamp,
};
use crate::services::{monotonic_ns, Pub, ServiceError, ServiceSpec, Services, Sub};

/// Every header starts with a [`Stamp`].
pub trait Stamped {
    fn stamp(&self) -> &Stamp;
    fn stamp_mut(&mut self) -> &mut Stamp;
}

macro_rules! stamped {
    ($($t:ty),*) => {$(
        impl Stamped for $t {
            fn stamp(&self) -> &Stamp { &self.stamp }
            fn stamp_mut(&mut self) -> &mut Stamp { &mut self.stamp }
        }
    )*};
}
stamped!(
    ScanHeader,
    SegmentsHeader,
    RegistrationsHeader,
    BeliefHeader,
    CommandHeader
);

fn ready_event(spec: &ServiceSpec) -> String {
    format!("{}/ready", spec.name)
}

/// A wait's timeout as the listener's socket takes it: iceoryx2 hands it over as a `timeval`
/// of whole microseconds, and a timeout under one microsecond becomes {0, 0}, which the socket
/// reads as "wait for ever" — a free-running robot whose next scan was due in 500 ns hung
/// there. At least a millisecond, then.
fn socket_timeout(timeout: Duration) -> Duration {
    timeout.max(Duration::from_millis(1))
}

/// The reading end of one service.
pub struct Inbox<T: Debug + ZeroCopySend + 'static, H: Debug + ZeroCopySend + 'static> {
    subscriber: Sub<T, H>,
    listener: Listener<ipc::Service>,
}

pub type Received<T, H> = Sample<ipc::Service, [T], H>;

impl<T, H> Inbox<T, H>
where
    T: Debug + ZeroCopySend + 'static,
    H: Debug + ZeroCopySend + Default + 'static,
{
    pub fn open(services: &Services, spec: &ServiceSpec) -> Result<Self, ServiceError> {
        // The listener first: a publisher that sees the subscriber may send at once, and its
        // "ready" must find someone listening (else the sample waits for the next one).
        let name = ready_event(spec);
        let listener = services
            .event(&name)?
            .listener_builder()
            .create()
            .map_err(|e| ServiceError {
                service: name,
                what: format!("cannot create a listener: {e:?}"),
            })?;
        let subscriber = services.subscriber::<T, H>(spec)?;
        Ok(Self {
            subscriber,
            listener,
        })
    }

    /// The event that announces samples, for a process that waits on several inboxes at once
    /// (a `WaitSet`).
    pub fn listener(&self) -> &Listener<ipc::Service> {
        &self.listener
    }

    /// Hands every sample waiting now to `each`, consuming the events that announced them (so
    /// that a WaitSet does not wake again for them).
    pub fn drain(&self, each: impl FnMut(Received<T, H>)) -> Result<(), ServiceError> {
        self.take_events()?;
        self.receive_all(each)
    }

    /// Consumes the events that announced samples, leaving the samples where they are (in the
    /// service's shared memory, up to the subscriber's buffer): whether any came.
    pub fn take_events(&self) -> Result<bool, ServiceError> {
        let mut any = false;
        self.listener
            .try_wait(|_| any = true)
            .map_err(|e| inbox_error(format!("events: {e:?}")))?;
        Ok(any)
    }

    /// Hands every sample waiting now to `each`.
    pub fn receive_all(&self, mut each: impl FnMut(Received<T, H>)) -> Result<(), ServiceError> {
        while let Some(s) = self
            .subscriber
            .receive()
            .map_err(|e| inbox_error(format!("receive: {e:?}")))?
        {
            each(s);
        }
        Ok(())
    }

    /// Waits up to `timeout` for a sample to be announced, without taking it.
    pub fn wait(&self, timeout: Duration) -> Result<(), ServiceError> {
        if timeout.is_zero() {
            return Ok(());
        }
        match self.listener.timed_wait(|_| {}, socket_timeout(timeout)) {
            Ok(_) | Err(ListenerWaitError::InterruptSignal) => Ok(()),
            Err(e) => Err(inbox_error(format!("wait: {e:?}"))),
        }
    }

    /// The next sample, waiting up to `timeout` for one to be announced (not at all for zero).
    pub fn next(&self, timeout: Duration) -> Result<Option<Received<T, H>>, ServiceError> {
        if let Some(s) = self
            .subscriber
            .receive()
            .map_err(|e| inbox_error(format!("receive: {e:?}")))?
        {
            return Ok(Some(s));
        }
        if timeout.is_zero() {
            // A zero timeout would block for good in the socket underneath: do not wait at all.
            return Ok(None);
        }
        match self.listener.timed_wait(|_| {}, socket_timeout(timeout)) {
            Ok(_) => {}
            // A signal cut the wait short: no sample; the caller's node sees a termination.
            Err(ListenerWaitError::InterruptSignal) => return Ok(None),
            Err(e) => return Err(inbox_error(format!("wait: {e:?}"))),
        }
        self.subscriber
            .receive()
            .map_err(|e| inbox_error(format!("receive: {e:?}")))
    }
}

/// The writing end of one service.
pub struct Outbox<T: Debug + ZeroCopySend + 'static, H: Debug + ZeroCopySend + 'static> {
    factory: PubSubFactory<ipc::Service, [T], H>,
    publisher: Pub<T, H>,
    notifier: Notifier<ipc::Service>,
    name: String,
}

impl<T, H> Outbox<T, H>
where
    T: Debug + ZeroCopySend + 'static,
    H: Debug + ZeroCopySend + Default + Stamped + 'static,
{
    pub fn open(services: &Services, spec: &ServiceSpec) -> Result<Self, ServiceError> {
        let factory = services.factory::<T, H>(spec)?;
        let publisher = services.publisher_on(&factory, spec)?;
        let name = ready_event(spec);
        let notifier = services
            .event(&name)?
            .notifier_builder()
            .create()
            .map_err(|e| ServiceError {
                service: name.clone(),
                what: format!("cannot create a notifier: {e:?}"),
            })?;
        Ok(Self {
            factory,
            publisher,
            notifier,
            name: services.full_name(spec),
        })
    }

    /// Subscribers connected now.
    pub fn subscribers(&self) -> usize {
        self.factory.dynamic_config().number_of_subscribers()
    }

    /// Writes `len` elements produced by `fill` straight into shared memory, with `header`
    /// (its `publish_ns` set now), sends, and wakes the readers.
    pub fn send(
        &self,
        mut header: H,
        len: usize,
        fill: impl FnMut(usize) -> T,
    ) -> Result<(), ServiceError> {
        let err = |what: String| ServiceError {
            service: self.name.clone(),
            what,
        };
        let sample = self
            .publisher
            .loan_slice_uninit(len)
            .map_err(|e| err(format!("loan of {len}: {e:?}")))?;
        let mut written = sample.write_from_fn(fill);
        header.stamp_mut().publish_ns = monotonic_ns();
        *written.user_header_mut() = header;
        written.send().map_err(|e| err(format!("send: {e:?}")))?;
        self.notifier
            .notify()
            .map_err(|e| err(format!("notify: {e:?}")))?;
        Ok(())
    }
}

/// An inbox's failure to read its service.
fn inbox_error(what: String) -> ServiceError {
    ServiceError {
        service: "inbox".into(),
        what,
    }
}
