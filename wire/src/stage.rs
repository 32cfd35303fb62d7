//! What every process of the graph does the same way: keep its state where a restart finds it,
//! report a fatal error, and (for the launcher and tests) never leave a child behind.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result};
use serde::de::DeserializeOwned;
use serde::Serialize;

/// A stage's state after each seq, kept in memory and (with `--state DIR`) on disk, so that a
/// repeated seq (pr2sim sends a scan again when the pipeline went silent) is recomputed from
/// the state before it, in this process or in one restarted after a crash: the same inputs
/// then give the same outputs.
pub struct StateStore<T> {
    dir: Option<PathBuf>,
    after: BTreeMap<u64, T>,
}

/// States kept, the newest; a repeat is of the last seq or the one before.
const KEEP: usize = 3;

impl<T: Clone + Serialize + DeserializeOwned> StateStore<T> {
    pub fn open(dir: Option<&Path>) -> Result<Self> {
        if let Some(d) = dir {
            std::fs::create_dir_all(d).with_context(|| format!("creating {}", d.display()))?;
        }
        Ok(Self {
            dir: dir.map(Path::to_path_buf),
            after: BTreeMap::new(),
        })
    }

    fn file(dir: &Path, seq: u64) -> PathBuf {
        dir.join(format!("{seq}.json"))
    }

    /// The state after `seq`, from memory or, in a restarted process, from disk.
    pub fn after(&self, seq: u64) -> Option<T> {
        if let Some(s) = self.after.get(&seq) {
            return Some(s.clone());
        }
        let path = Self::file(self.dir.as_ref()?, seq);
        let text = std::fs::read_to_string(&path).ok()?;
        match serde_json::from_str(&text) {
            Ok(s) => Some(s),
            Err(e) => {
                eprintln!(
                    "state {}: unreadable ({e}); starting afresh",
                    path.display()
                );
                None
            }
        }
    }

    /// The state after the newest seq before `seq`, and that seq: in lockstep seq − 1; when
    /// scans were lost on the way (a robot scanning faster than the pipeline), the last one
    /// this stage did see, so that its state carries on rather than starting afresh.
    pub fn latest_before(&self, seq: u64) -> Option<(u64, T)> {
        let in_memory = self.after.range(..seq).next_back().map(|(&k, _)| k);
        // In lockstep it is seq − 1, kept here: nothing on disk can be newer, so the folder is
        // not listed on every message.
        if let Some(k) = in_memory.filter(|&k| k + 1 == seq) {
            return Some((k, self.after[&k].clone()));
        }
        let on_disk = self.dir.as_ref().and_then(|d| {
            std::fs::read_dir(d)
                .ok()?
                .filter_map(|e| {
                    let name = e.ok()?.file_name();
                    name.to_str()?.strip_suffix(".json")?.parse::<u64>().ok()
                })
                .filter(|&k| k < seq)
                .max()
        });
        let newest = in_memory.max(on_disk)?;
        Some((newest, self.after(newest)?))
    }

    /// Keeps the state after `seq` (written to a temporary file, then renamed: a crash never
    /// leaves half a state).
    pub fn keep(&mut self, seq: u64, state: T) -> Result<()> {
        if let Some(dir) = &self.dir {
            let path = Self::file(dir, seq);
            let tmp = path.with_extension("json.tmp");
            std::fs::write(&tmp, serde_json::to_vec(&state)?)
                .with_context(|| format!("writing {}", tmp.display()))?;
            std::fs::rename(&tmp, &path).with_context(|| format!("renaming {}", tmp.display()))?;
            if let Some(old) = seq.checked_sub(KEEP as u64) {
                let _ = std::fs::remove_file(Self::file(dir, old));
            }
        }
        self.after.insert(seq, state);
        while self.after.len() > KEEP {
            self.after.pop_first();
        }
        Ok(())
    }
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
        self.ask_to_stop();
        self.0.wait()
    }

    /// Sends the child SIGTERM.
    pub fn ask_to_stop(&self) {
        // SAFETY: kill(2) with the pid of a child this guard owns and has not reaped.
        unsafe { libc::kill(self.0.id() as i32, libc::SIGTERM) };
    }

    /// Waits for the child to end on its own and collects what it printed, as
    /// `Child::wait_with_output` does (both pipes read at once: neither can fill and stall it).
    pub fn wait_with_output(&mut self) -> std::io::Result<std::process::Output> {
        use std::io::Read;
        let stderr = self.0.stderr.take();
        let errors = std::thread::spawn(move || {
            let mut bytes = Vec::new();
            if let Some(mut e) = stderr {
                let _ = e.read_to_end(&mut bytes);
            }
            bytes
        });
        let mut stdout = Vec::new();
        if let Some(mut o) = self.0.stdout.take() {
            o.read_to_end(&mut stdout)?;
        }
        let stderr = errors.join().unwrap_or_default();
        let status = self.0.wait()?;
        Ok(std::process::Output {
            status,
            stdout,
            stderr,
        })
    }
}

impl Drop for ChildGuard {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_latest_state_before_a_seq_skips_the_seqs_never_seen() {
        let dir = tempfile::tempdir().unwrap();
        let mut store = StateStore::<u32>::open(Some(dir.path())).unwrap();
        store.keep(3, 30).unwrap();
        store.keep(7, 70).unwrap();
        assert_eq!(store.latest_before(8), Some((7, 70)), "lockstep: seq − 1");
        assert_eq!(store.latest_before(12), Some((7, 70)), "8 … 11 lost");
        assert_eq!(
            store.latest_before(7),
            Some((3, 30)),
            "a repeat of 7 starts from before it"
        );
        assert_eq!(store.latest_before(3), None);
        // A restarted process finds the same on disk.
        let again = StateStore::<u32>::open(Some(dir.path())).unwrap();
        assert_eq!(again.latest_before(12), Some((7, 70)));
    }
}
