//! The processes of a graph: started in a process group of their own (a Ctrl-C at the terminal
//! reaches only the launcher, which stops them in order) and tied to the launcher's life
//! (PR_SET_PDEATHSIG: if it dies, even by SIGKILL, they are killed), restarted with backoff when
//! they fail, stopped SIGINT → SIGTERM → SIGKILL.

use std::fs::File;
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use crate::graph::{Launch, NodeSpec, RestartPolicy, Role};

#[derive(Clone, Debug, PartialEq)]
pub enum NodeState {
    Running,
    /// Failed; started again at the instant given.
    Restarting(Instant),
    /// Ended by itself with success (pr2sim after the decision).
    Done,
    /// Failed for good (no restarts left, or none allowed).
    Failed(String),
    /// Stopped by the launcher.
    Stopped,
}

pub struct Node {
    pub spec: NodeSpec,
    pub launch: Launch,
    pub state: NodeState,
    pub restarts: u32,
    pub log: PathBuf,
    child: Option<Child>,
}

impl Node {
    pub fn name(&self) -> &str {
        self.spec.name()
    }

    pub fn role(&self) -> Role {
        self.spec.role
    }

    pub fn pid(&self) -> Option<u32> {
        self.child.as_ref().map(Child::id)
    }

    /// The last lines the process wrote (stdout and stderr go to its log file).
    pub fn log_tail(&self, lines: usize) -> String {
        let text = std::fs::read_to_string(&self.log).unwrap_or_default();
        let all: Vec<&str> = text.lines().collect();
        all[all.len().saturating_sub(lines)..].join("\n")
    }

    /// CPU time (user + system, s) and peak resident memory (MiB) of the running process, over
    /// its life so far (startup included), from /proc.
    pub fn usage(&self) -> Option<Usage> {
        usage_of(self.pid()?)
    }
    fn signal(&self, sig: i32) {
        if let Some(c) = &self.child {
            // SAFETY: kill(2) on the pid of a child this node owns and has not yet reaped.
            unsafe { libc::kill(c.id() as i32, sig) };
        }
    }
}

/// CPU time and memory of process `pid`, from /proc (None once it is gone).
pub fn usage_of(pid: u32) -> Option<Usage> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // Fields after the command name, which is in parentheses and may hold spaces.
    let rest = &stat[stat.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks = f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?;
    // SAFETY: sysconf has no preconditions.
    let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) } as f64;
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let kb = |key: &str| {
        status
            .lines()
            .find_map(|l| l.strip_prefix(key))
            .and_then(|v| v.split_whitespace().next()?.parse::<f64>().ok())
    };
    let (hwm_kb, rss_kb) = (kb("VmHWM:")?, kb("VmRSS:")?);
    Some(Usage {
        cpu_s: ticks / hz.max(1.0),
        peak_mib: hwm_kb / 1024.0,
        rss_mib: rss_kb / 1024.0,
    })
}

#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Usage {
    pub cpu_s: f64,
    pub peak_mib: f64,
    /// Resident now (shared memory it mapped included).
    #[serde(default)]
    pub rss_mib: f64,
}

/// What happened to a node since the last poll.
#[derive(Debug)]
pub enum Event {
    Exited {
        node: usize,
        status: String,
        will_restart: bool,
    },
    Restarted {
        node: usize,
        restarts: u32,
    },
}

fn describe(status: ExitStatus) -> String {
    match (status.code(), status.signal()) {
        (Some(c), _) => format!("exit code {c}"),
        (None, Some(s)) => format!("killed by signal {s}"),
        _ => "ended".into(),
    }
}

pub struct Supervisor {
    pub nodes: Vec<Node>,
}

impl Supervisor {
    pub fn new(nodes: Vec<(NodeSpec, Launch)>, log_dir: &Path) -> Self {
        Self {
            nodes: nodes
                .into_iter()
                .map(|(spec, launch)| Node {
                    log: log_dir.join(format!("{}.log", spec.name())),
                    spec,
                    launch,
                    state: NodeState::Stopped,
                    restarts: 0,
                    child: None,
                })
                .collect(),
        }
    }

    pub fn index(&self, role: Role) -> Option<usize> {
        self.nodes.iter().position(|n| n.role() == role)
    }

    /// Starts node `i` (again).
    pub fn start(&mut self, i: usize) -> std::io::Result<()> {
        let node = &mut self.nodes[i];
        let log = File::options().create(true).append(true).open(&node.log)?;
        let parent = std::process::id() as i32;
        let mut cmd = Command::new(&node.launch.program);
        cmd.args(&node.launch.args)
            .envs(node.launch.env.iter().map(|(k, v)| (k, v)))
            .stdin(Stdio::null())
            .stdout(log.try_clone()?)
            .stderr(log)
            .process_group(0);
        // SAFETY: the closure runs in the child between fork and exec and calls only
        // async-signal-safe functions (prctl, getppid, _exit).
        unsafe {
            cmd.pre_exec(move || {
                if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                // The launcher may have died before prctl took effect.
                if libc::getppid() != parent {
                    libc::_exit(1);
                }
                Ok(())
            });
        }
        let child = cmd.spawn().map_err(|e| {
            std::io::Error::new(
                e.kind(),
                format!("starting {}: {e}", node.launch.program.display()),
            )
        })?;
        node.child = Some(child);
        node.state = NodeState::Running;
        Ok(())
    }

    /// Reaps nodes that ended, schedules restarts by their policy, and starts those whose
    /// backoff has passed. The robot (pr2sim, a source) ending with success is the end of a run,
    /// not a failure.
    pub fn poll(&mut self) -> Vec<Event> {
        let mut events = Vec::new();
        for i in 0..self.nodes.len() {
            let node = &mut self.nodes[i];
            if let Some(child) = node.child.as_mut() {
                if let Ok(Some(status)) = child.try_wait() {
                    node.child = None;
                    let done = status.success() && node.role().is_robot();
                    let can_restart = node.spec.restart == RestartPolicy::OnFailure
                        && node.restarts < node.spec.max_restarts;
                    let will_restart = !done && can_restart;
                    node.state = if done {
                        NodeState::Done
                    } else if will_restart {
                        NodeState::Restarting(Instant::now() + node.spec.backoff(node.restarts))
                    } else {
                        NodeState::Failed(describe(status))
                    };
                    events.push(Event::Exited {
                        node: i,
                        status: describe(status),
                        will_restart,
                    });
                }
            }
            if let NodeState::Restarting(at) = self.nodes[i].state {
                if Instant::now() >= at {
                    self.nodes[i].restarts += 1;
                    match self.start(i) {
                        Ok(()) => events.push(Event::Restarted {
                            node: i,
                            restarts: self.nodes[i].restarts,
                        }),
                        Err(e) => self.nodes[i].state = NodeState::Failed(e.to_string()),
                    }
                }
            }
        }
        events
    }

    /// Stops the nodes in `order`, each SIGINT, then SIGTERM, then SIGKILL, waiting `grace`
    /// after each signal for it to end.
    pub fn stop(&mut self, order: &[usize], grace: Duration) {
        for &i in order {
            let node = &mut self.nodes[i];
            if node.child.is_none() {
                if let NodeState::Restarting(_) = node.state {
                    node.state = NodeState::Stopped;
                }
                continue;
            }
            for sig in [libc::SIGINT, libc::SIGTERM, libc::SIGKILL] {
                node.signal(sig);
                let deadline = Instant::now() + grace;
                let mut ended = false;
                while Instant::now() < deadline {
                    if let Some(Ok(Some(_))) = node.child.as_mut().map(Child::try_wait) {
                        ended = true;
                        break;
                    }
                    std::thread::sleep(Duration::from_millis(10));
                }
                if ended {
                    break;
                }
            }
            if let Some(mut c) = node.child.take() {
                let _ = c.wait();
            }
            if !matches!(node.state, NodeState::Failed(_) | NodeState::Done) {
                node.state = NodeState::Stopped;
            }
        }
    }

    /// Stops every node: the robot, the stages, then those that watch every channel (the
    /// recorder, the bridge), so that they see the run to its end.
    pub fn stop_all(&mut self, grace: Duration) {
        let (mut order, watchers): (Vec<usize>, Vec<usize>) =
            (0..self.nodes.len()).partition(|&i| !self.nodes[i].role().watches_all());
        order.extend(watchers);
        self.stop(&order, grace);
    }
}

impl Drop for Supervisor {
    fn drop(&mut self) {
        // However the launcher ends (an error, a panic), no child outlives it.
        for node in &mut self.nodes {
            if let Some(mut c) = node.child.take() {
                let _ = c.kill();
                let _ = c.wait();
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::graph::NodeSpec;

    fn node(script: &str, restart: RestartPolicy, max_restarts: u32) -> (NodeSpec, Launch) {
        (
            NodeSpec {
                role: Role::Segmenter,
                name: None,
                binary: None,
                args: Vec::new(),
                restart,
                max_restarts,
                backoff_ms: 50,
                max_backoff_ms: 100,
            },
            Launch {
                program: "/bin/sh".into(),
                args: vec!["-c".into(), script.into()],
                params_file: None,
                env: Vec::new(),
            },
        )
    }

    #[test]
    fn a_failing_node_is_restarted_with_backoff_until_it_has_no_restarts_left() {
        let dir = tempfile::tempdir().unwrap();
        let mut sup = Supervisor::new(
            vec![node("echo started; exit 3", RestartPolicy::OnFailure, 3)],
            dir.path(),
        );
        let t = Instant::now();
        sup.start(0).unwrap();
        let mut restarted = Vec::new();
        while !matches!(sup.nodes[0].state, NodeState::Failed(_)) {
            for e in sup.poll() {
                if let Event::Restarted { restarts, .. } = e {
                    restarted.push(restarts);
                }
            }
            assert!(t.elapsed() < Duration::from_secs(10), "never gave up");
            std::thread::sleep(Duration::from_millis(5));
        }
        assert_eq!(restarted, [1, 2, 3]);
        // Backoffs 50, 100, 100 ms.
        assert!(
            t.elapsed() >= Duration::from_millis(250),
            "{:?}",
            t.elapsed()
        );
        assert_eq!(sup.nodes[0].state, NodeState::Failed("exit code 3".into()));
        assert_eq!(
            sup.nodes[0].log_tail(10).lines().count(),
            4,
            "every start logged"
        );
    }

    #[test]
    fn a_node_that_ignores_sigint_and_sigterm_is_killed() {
        let dir = tempfile::tempdir().unwrap();
        let mut sup = Supervisor::new(
            vec![
                node(
                    "trap '' INT TERM; echo ready; sleep 30",
                    RestartPolicy::Never,
                    0,
                ),
                node("sleep 30", RestartPolicy::Never, 0),
            ],
            dir.path(),
        );
        sup.nodes[1].spec.name = Some("other".into());
        sup.start(0).unwrap();
        sup.start(1).unwrap();
        // Let the shell set its traps before it is signalled.
        while !sup.nodes[0].log_tail(1).contains("ready") {
            std::thread::sleep(Duration::from_millis(5));
        }
        let t = Instant::now();
        sup.stop_all(Duration::from_millis(200));
        // SIGINT and SIGTERM each waited out, then SIGKILL; the other went at SIGINT.
        let took = t.elapsed();
        assert!(took >= Duration::from_millis(400), "{took:?}");
        assert!(took < Duration::from_secs(5), "{took:?}");
        assert!(sup.nodes.iter().all(|n| n.state == NodeState::Stopped));
        assert!(sup.nodes.iter().all(|n| n.pid().is_none()));
    }
}
