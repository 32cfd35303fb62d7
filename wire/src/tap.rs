//! Every service of a graph read at once, each sample copied out of shared memory as a
//! [`LogMessage`]: what the recorder logs, the launcher watches and replay collects.

use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::*;

use crate::log::{LogMessage, Owned};
use crate::messages::{
    BeliefHeader, CommandHeader, HypothesisRecord, LabelledPoint, Registration,
    RegistrationsHeader, ScanHeader, SegmentsHeader, WirePoint,
};
use crate::services::{ServiceError, BELIEF, COMMAND, REGISTRATIONS, SCAN, SEGMENTS};
use crate::{Inbox, Services};

/// A subscriber on each of the five services.
pub struct Tap {
    scans: Inbox<WirePoint, ScanHeader>,
    segments: Inbox<LabelledPoint, SegmentsHeader>,
    registrations: Inbox<Registration, RegistrationsHeader>,
    beliefs: Inbox<HypothesisRecord, BeliefHeader>,
    commands: Inbox<u8, CommandHeader>,
}

impl Tap {
    pub fn open(services: &Services) -> Result<Self, ServiceError> {
        Ok(Self {
            scans: Inbox::open(services, &SCAN)?,
            segments: Inbox::open(services, &SEGMENTS)?,
            registrations: Inbox::open(services, &REGISTRATIONS)?,
            beliefs: Inbox::open(services, &BELIEF)?,
            commands: Inbox::open(services, &COMMAND)?,
        })
    }

    /// The five "ready" events, to attach to a WaitSet.
    pub fn listeners(&self) -> [&Listener<ipc::Service>; 5] {
        [
            self.scans.listener(),
            self.segments.listener(),
            self.registrations.listener(),
            self.beliefs.listener(),
            self.commands.listener(),
        ]
    }

    /// Every sample waiting now, copied, in pipeline order of the services.
    pub fn drain(&self, mut each: impl FnMut(LogMessage)) -> Result<(), ServiceError> {
        self.scans.drain(|s| {
            each(LogMessage::Scan(Owned {
                header: *s.user_header(),
                payload: s.payload().to_vec(),
            }))
        })?;
        self.segments.drain(|s| {
            each(LogMessage::Segments(Owned {
                header: *s.user_header(),
                payload: s.payload().to_vec(),
            }))
        })?;
        self.registrations.drain(|s| {
            each(LogMessage::Registrations(Owned {
                header: *s.user_header(),
                payload: s.payload().to_vec(),
            }))
        })?;
        self.beliefs.drain(|s| {
            each(LogMessage::Belief(Owned {
                header: *s.user_header(),
                payload: s.payload().to_vec(),
            }))
        })?;
        self.commands.drain(|s| {
            each(LogMessage::Command(Owned {
                header: *s.user_header(),
                payload: s.payload().to_vec(),
            }))
        })
    }
}
