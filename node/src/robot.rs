//! What every robot process (pr2sim, the recorded-cloud source) shares: its two ports — the
//! scans it sends, the commands it takes — opened, and the wait for a reader of the scans (a
//! scan sent before the segmenter listens is not kept for it).

use std::time::{Duration, Instant};

use anyhow::Result;
use wire::messages::{CommandHeader, ScanHeader, WirePoint};
use wire::services::{COMMAND, SCAN};
use wire::{Inbox, Outbox, Services};

/// A robot's ports.
pub struct RobotPorts {
    pub scans: Outbox<WirePoint, ScanHeader>,
    pub commands: Inbox<u8, CommandHeader>,
}

impl RobotPorts {
    /// Opens both and waits at most `wait_s` for a reader of the scans.
    pub fn open(services: &Services, wait_s: f64) -> Result<Self> {
        let scans = Outbox::<WirePoint, ScanHeader>::open(services, &SCAN)?;
        let commands = Inbox::<u8, CommandHeader>::open(services, &COMMAND)?;
        let deadline = Instant::now() + crate::flags::seconds(wait_s, "--wait")?;
        while scans.subscribers() == 0 {
            anyhow::ensure!(
                Instant::now() < deadline,
                "nobody subscribed to the scans within {wait_s} s"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
        Ok(Self { scans, commands })
    }
}
