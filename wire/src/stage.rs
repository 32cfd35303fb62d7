//! What every stage process does the same way: read its parameters, report a fatal error.

use std::path::Path;
use std::process::ExitCode;

use anyhow::{Context, Result};
use serde::de::DeserializeOwned;

/// Parameters from an optional TOML file, the defaults for whatever it leaves out.
pub fn load_params<T: DeserializeOwned + Default>(path: Option<&Path>, stage: &str) -> Result<T> {
    let Some(p) = path else {
        return Ok(T::default());
    };
    let text = std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
    toml::from_str(&text).with_context(|| format!("{}: not valid {stage} parameters", p.display()))
}

/// The exit of a stage's `main`: 0, or 1 with the chain of causes on stderr.
pub fn exit_code(stage: &str, result: Result<()>) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{stage}: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// A child process that is killed and reaped when this is dropped, however the owner ends (a
/// failed test included): no orphan keeps running, or holds its parent's pipes open.
pub struct ChildGuard(pub std::process::Child);

impl ChildGuard {
    /// Asks the child to stop (SIGTERM) and waits for its exit status.
    pub fn terminate(&mut self) -> std::io::Result<std::process::ExitStatus> {
        // SAFETY: kill(2) with the pid of a child this guard owns and has not reaped.
        unsafe { libc::kill(self.0.id() as i32, libc::SIGTERM) };
        self.0.wait()
    }
}

impl Drop for ChildGuard {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}
