//! The graph file: which processes make up a run, with their parameters and restart policies,
//! and the command line each one gets (`launcher/graphs/closed_loop.toml` is the built-in one).

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use world::Rig;

use crate::episode::StageParams;

/// What a node is: it decides the flags and parameters the launcher gives the process.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Role {
    Pr2sim,
    /// Recorded clouds in place of the robot (`vantage run --source`).
    Source,
    Segmenter,
    Registrar,
    Belief,
    Planner,
    Recorder,
    /// The live view for Foxglove (`vantage run|soak --live`).
    Bridge,
}

impl Role {
    pub const ALL: [Role; 8] = [
        Role::Pr2sim,
        Role::Source,
        Role::Segmenter,
        Role::Registrar,
        Role::Belief,
        Role::Planner,
        Role::Recorder,
        Role::Bridge,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Role::Pr2sim => "pr2sim",
            Role::Source => "source",
            Role::Segmenter => "segmenter",
            Role::Registrar => "registrar",
            Role::Belief => "belief",
            Role::Planner => "planner",
            Role::Recorder => "recorder",
            Role::Bridge => "bridge",
        }
    }

    /// The stages every run needs; the recorder and the bridge are optional, and the scans
    /// come from one robot: pr2sim or a source of recorded clouds.
    pub fn required(self) -> bool {
        !matches!(self, Role::Recorder | Role::Bridge) && !self.is_robot()
    }

    /// A node that reads every channel and writes none (the recorder, the bridge).
    pub fn watches_all(self) -> bool {
        matches!(self, Role::Recorder | Role::Bridge)
    }

    /// Where the scans come from: started last, once every stage listens; its ending with
    /// success is the end of the run.
    pub fn is_robot(self) -> bool {
        matches!(self, Role::Pr2sim | Role::Source)
    }
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RestartPolicy {
    Never,
    #[default]
    OnFailure,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NodeSpec {
    pub role: Role,
    /// Unique within the graph; the role's name by default.
    #[serde(default)]
    pub name: Option<String>,
    /// A binary beside `vantage` (the role's own by default), or a path.
    #[serde(default)]
    pub binary: Option<String>,
    /// Added to the command line after the launcher's flags.
    #[serde(default)]
    pub args: Vec<String>,
    #[serde(default)]
    pub restart: RestartPolicy,
    #[serde(default = "default_max_restarts")]
    pub max_restarts: u32,
    #[serde(default = "default_backoff_ms")]
    pub backoff_ms: u64,
    #[serde(default = "default_max_backoff_ms")]
    pub max_backoff_ms: u64,
}

fn default_max_restarts() -> u32 {
    5
}
fn default_backoff_ms() -> u64 {
    200
}
fn default_max_backoff_ms() -> u64 {
    5000
}

impl NodeSpec {
    pub fn name(&self) -> &str {
        self.name.as_deref().unwrap_or(self.role.name())
    }

    /// The wait before restart number `n` (from 0): doubled each time, capped.
    pub fn backoff(&self, n: u32) -> std::time::Duration {
        let ms = self
            .backoff_ms
            .saturating_mul(1u64 << n.min(20))
            .min(self.max_backoff_ms.max(self.backoff_ms));
        std::time::Duration::from_millis(ms)
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct GraphFile {
    #[serde(default = "default_prefix")]
    prefix: String,
    #[serde(default)]
    params: StageParams,
    #[serde(rename = "node")]
    nodes: Vec<NodeSpec>,
}

fn default_prefix() -> String {
    "vantage".into()
}

/// A graph, checked: every stage once, names unique.
#[derive(Clone, Debug)]
pub struct Graph {
    pub prefix: String,
    pub params: StageParams,
    pub nodes: Vec<NodeSpec>,
    /// The file's text, kept in the log so that a replay can reproduce the run.
    pub text: String,
    /// Where it came from: a path, or "built-in".
    pub source: String,
}

pub const BUILTIN: &str = include_str!("../graphs/closed_loop.toml");

#[derive(Debug, thiserror::Error)]
pub enum GraphError {
    #[error("{source_name}: {message}")]
    Invalid {
        source_name: String,
        message: String,
    },
    #[error("reading {path}: {cause}")]
    Io {
        path: PathBuf,
        cause: std::io::Error,
    },
}

impl Graph {
    pub fn builtin() -> Self {
        Self::parse(BUILTIN, "built-in graph").expect("the built-in graph is valid")
    }

    pub fn load(path: &Path) -> Result<Self, GraphError> {
        let text = std::fs::read_to_string(path).map_err(|source| GraphError::Io {
            path: path.into(),
            cause: source,
        })?;
        Self::parse(&text, &path.display().to_string())
    }

    pub fn parse(text: &str, source: &str) -> Result<Self, GraphError> {
        let invalid = |message: String| GraphError::Invalid {
            source_name: source.into(),
            message,
        };
        // toml's message names the line, the column and the field.
        let file: GraphFile = toml::from_str(text).map_err(|e| invalid(e.to_string()))?;
        for role in Role::ALL {
            let n = file.nodes.iter().filter(|n| n.role == role).count();
            if n > 1 {
                return Err(invalid(format!(
                    "{n} nodes with role {}: a graph has one of each",
                    role.name()
                )));
            }
            if n == 0 && role.required() {
                return Err(invalid(format!("no node with role {}", role.name())));
            }
        }
        let robots = file.nodes.iter().filter(|n| n.role.is_robot()).count();
        if robots != 1 {
            return Err(invalid(format!(
                "{robots} nodes with role pr2sim or source: a graph has one robot"
            )));
        }
        for (i, a) in file.nodes.iter().enumerate() {
            if file.nodes[..i].iter().any(|b| b.name() == a.name()) {
                return Err(invalid(format!("two nodes are named {}", a.name())));
            }
        }
        if file.prefix.is_empty() || file.prefix.contains(char::is_whitespace) {
            return Err(invalid(format!(
                "prefix {:?}: not a service prefix",
                file.prefix
            )));
        }
        Ok(Self {
            prefix: file.prefix,
            params: file.params,
            nodes: file.nodes,
            text: text.to_string(),
            source: source.into(),
        })
    }

    pub fn has(&self, role: Role) -> bool {
        self.nodes.iter().any(|n| n.role == role)
    }

    /// The node the scans come from.
    pub fn robot(&self) -> &NodeSpec {
        self.nodes
            .iter()
            .find(|n| n.role.is_robot())
            .expect("a checked graph has one robot")
    }

    /// The bridge node, added (restarted if it fails: a client cannot make it fail, a port
    /// taken can) when the graph has none.
    fn bridge(&mut self) -> &mut NodeSpec {
        if !self.has(Role::Bridge) {
            self.nodes.insert(
                0,
                NodeSpec {
                    role: Role::Bridge,
                    name: None,
                    binary: None,
                    args: Vec::new(),
                    restart: RestartPolicy::OnFailure,
                    max_restarts: default_max_restarts(),
                    backoff_ms: default_backoff_ms(),
                    max_backoff_ms: default_max_backoff_ms(),
                },
            );
        }
        let i = self.nodes.iter().position(|n| n.role == Role::Bridge);
        &mut self.nodes[i.expect("just added")]
    }

    /// The same graph with the live view (`vantage run|soak --live ADDR`): the bridge serves
    /// the Foxglove WebSocket protocol on `addr` (the last address given).
    pub fn with_live(mut self, addr: &str) -> Self {
        let b = self.bridge();
        if let Some(i) = b.args.iter().position(|a| a == "--live") {
            b.args.drain(i..(i + 2).min(b.args.len()));
        }
        b.args.extend(["--live".to_string(), addr.to_string()]);
        self
    }

    /// The same graph with these arguments added to its robot's (pr2sim's) own; unchanged when
    /// it has no pr2sim.
    pub fn with_robot_args(mut self, args: &[String]) -> Self {
        if let Some(robot) = self.nodes.iter_mut().find(|n| n.role == Role::Pr2sim) {
            robot.args.extend(args.iter().cloned());
        }
        self
    }

    /// The same graph with every channel published as ROS 2 topics over DDS (`--ros2`).
    pub fn with_ros2(mut self) -> Self {
        let b = self.bridge();
        if !b.args.iter().any(|a| a == "--ros2") {
            b.args.push("--ros2".into());
        }
        self
    }

    /// The same graph with real clouds in place of its robot (`vantage run --source`): the
    /// robot's node becomes a source node (`source` for recorded clouds, the bridge crate's
    /// `ros2source` for a ROS 2 topic) that is never restarted (a source restarted would send
    /// its views again). A ROS 2 source also publishes every channel on ROS 2 (`--ros2`).
    pub fn with_source(mut self, source: &SourceSettings) -> Self {
        for n in self.nodes.iter_mut().filter(|n| n.role.is_robot()) {
            *n = NodeSpec {
                role: Role::Source,
                name: None,
                binary: source.ros2.map(|_| "ros2source".to_string()),
                args: Vec::new(),
                restart: RestartPolicy::Never,
                ..n.clone()
            };
        }
        if source.ros2.is_some() {
            self = self.with_ros2();
        }
        self
    }
}

/// What the source node of a run on recorded clouds is told (`vantage run --source`).
#[derive(Clone, Debug)]
pub struct SourceSettings {
    /// The file, folder or bag (absolute); for a ROS 2 topic, the bag of its first cloud that
    /// the run was planned on.
    pub from: PathBuf,
    pub topic: Option<String>,
    pub world_frame: Option<String>,
    /// Sensor → pipeline frame for every view; `None`: each view's pose from the bag's /tf.
    pub to_frame: Option<nalgebra::Isometry3<f32>>,
    /// The target hint in the pipeline's frame.
    pub hint: cloud::Point,
    /// Scans live from the ROS 2 topic `topic` over DDS (`--source ros2:TOPIC`), not from `from`.
    pub ros2: Option<Ros2Source>,
}

/// A run on a ROS 2 topic.
#[derive(Clone, Copy, Debug)]
pub struct Ros2Source {
    /// End after this many views were answered (0: when the planner decides).
    pub views: u64,
}

impl SourceSettings {
    fn args(&self) -> Vec<String> {
        let mut args = match self.ros2 {
            Some(r) => vec!["--views".into(), r.views.to_string()],
            None => vec!["--from".into(), self.from.display().to_string()],
        };
        args.push(format!(
            "--hint={},{},{}",
            self.hint.x, self.hint.y, self.hint.z
        ));
        if let Some(t) = &self.topic {
            args.extend(["--topic".into(), t.clone()]);
        }
        if let Some(f) = &self.world_frame {
            args.extend(["--world-frame".into(), f.clone()]);
        }
        if let Some(p) = &self.to_frame {
            args.push(format!("--to-frame={}", node::flags::pose_text(p)));
        }
        args
    }
}

/// What the command line of `vantage run` decides for every node.
#[derive(Clone, Debug)]
pub struct RunSettings {
    pub prefix: String,
    pub scene: String,
    /// The database as every process opens it: "builtin" or a manifest's absolute path.
    pub db: String,
    /// [`world::Database::content_hash`]: a replay refuses a database that differs.
    pub db_hash: Option<String>,
    /// The database's class names, in order (the recorder names classes in the log with them).
    pub class_names: Vec<String>,
    pub seed: u64,
    pub params: StageParams,
    pub rig: Rig,
    pub record: Option<PathBuf>,
    /// Files the recorder keeps as metadata: (name, file).
    pub metadata: Vec<(String, PathBuf)>,
    /// Where the processes find the derived data (`$VANTAGE_CACHE` by default).
    pub cache: cache::Location,
    /// Recorded clouds in place of pr2sim's scans.
    pub source: Option<SourceSettings>,
}

impl RunSettings {
    /// The settings of a run of `scene` (as the user named it) with the database `db`.
    pub fn new(
        prefix: String,
        scene_name: &str,
        db: &world::Database,
        scene: &world::Scene,
        seed: u64,
        params: StageParams,
        record: Option<PathBuf>,
    ) -> Self {
        let rig = params.rig_or_of(scene);
        Self::with_rig(prefix, scene_name, db, seed, params, rig, record)
    }

    /// The settings of a run on recorded clouds (`vantage run --source`), named `name`; the
    /// rig is the one the run's first view placed.
    pub fn on_source(
        prefix: String,
        name: &str,
        db: &world::Database,
        seed: u64,
        params: StageParams,
        record: Option<PathBuf>,
        run: crate::recorded_run::RecordedRun,
    ) -> Self {
        Self {
            source: Some(run.source),
            ..Self::with_rig(prefix, name, db, seed, params, run.rig, record)
        }
    }

    fn with_rig(
        prefix: String,
        name: &str,
        db: &world::Database,
        seed: u64,
        params: StageParams,
        rig: Rig,
        record: Option<PathBuf>,
    ) -> Self {
        Self {
            prefix,
            scene: name.to_string(),
            db: db.absolute_origin(),
            db_hash: Some(db.content_hash()),
            class_names: db.objects.iter().map(|o| o.name.clone()).collect(),
            seed,
            rig,
            params,
            record,
            metadata: Vec::new(),
            cache: cache::Location::from_env(),
            source: None,
        }
    }
}

/// The file in a run's folder where the launcher leaves each process's CPU time and memory
/// before it stops the recorder, which keeps it as the log's `usage` metadata.
pub const USAGE_FILE: &str = "usage.toml";

/// One process to start: its program, arguments, and the parameters file written for it.
#[derive(Clone, Debug)]
pub struct Launch {
    pub program: PathBuf,
    pub args: Vec<String>,
    pub params_file: Option<PathBuf>,
    /// Set in its environment (the cache of derived data it reads).
    pub env: Vec<(String, std::ffi::OsString)>,
}

/// A binary beside the running `vantage` (where cargo puts every binary of the workspace), or
/// the path given.
pub fn find_binary(name: &str) -> PathBuf {
    if name.contains('/') {
        return PathBuf::from(name);
    }
    let here = std::env::current_exe()
        .ok()
        .and_then(|p| p.parent().map(Path::to_path_buf))
        .unwrap_or_default();
    here.join(name)
}

/// The TOML text of the parameters file every process of a run reads (each takes its tables):
/// the run's stage parameters with the scene's rig, so that the planner process plans with
/// the rig the closed loop in one process has.
pub fn params_text(s: &RunSettings) -> Result<String, toml::ser::Error> {
    toml::to_string(&StageParams {
        rig: Some(s.rig),
        ..s.params.clone()
    })
}

/// The stage parameters a log recorded: its `params` metadata, or, in a log from before every
/// process read one file, the per-process records put together.
pub fn params_of_log(log: &wire::log::Log) -> Option<String> {
    let toml_of = |key: &str| log.metadata.get(key).and_then(|m| m.get("toml"));
    if let Some(text) = toml_of("params") {
        return Some(text.clone());
    }
    let mut all = toml::Table::new();
    for (role, table) in [
        (Role::Pr2sim, "pr2"),
        (Role::Segmenter, "segmenter"),
        (Role::Registrar, "registrar"),
        (Role::Belief, "belief"),
    ] {
        if let Some(t) = toml_of(&format!("params/{}", role.name())) {
            all.insert(table.into(), toml::from_str::<toml::Table>(t).ok()?.into());
        }
    }
    // The planner's file had its tables already ([planner], [belief], [pr2], [rig]).
    if let Some(t) = toml_of("params/planner") {
        all.extend(toml::from_str::<toml::Table>(t).ok()?);
    }
    (!all.is_empty()).then(|| all.to_string())
}

impl Launch {
    /// The command line of `node`, given the parameters file written for it (see
    /// [`params_text`]); a log with no `--record` goes into `dir`.
    pub fn of(
        node: &NodeSpec,
        s: &RunSettings,
        params_file: Option<PathBuf>,
        dir: &Path,
    ) -> Launch {
        let program = find_binary(node.binary.as_deref().unwrap_or(node.role.name()));
        let mut args: Vec<String> = vec!["--prefix".into(), s.prefix.clone()];
        if let Some(f) = params_file.as_ref().filter(|_| !node.role.watches_all()) {
            args.extend(["--params".into(), f.display().to_string()]);
        }
        match node.role {
            Role::Pr2sim => args.extend([
                "--scene".into(),
                s.scene.clone(),
                "--db".into(),
                s.db.clone(),
                "--seed".into(),
                s.seed.to_string(),
            ]),
            Role::Source => {
                if let Some(src) = &s.source {
                    args.extend(src.args());
                }
            }
            Role::Segmenter => {}
            Role::Registrar | Role::Belief | Role::Planner => args.extend([
                "--db".into(),
                s.db.clone(),
                // Where a restarted process finds the state it had (the run's own folder).
                "--state".into(),
                dir.join("state").join(node.name()).display().to_string(),
            ]),
            Role::Bridge => {
                args.extend(["--class-names".into(), s.class_names.join(",")]);
            }
            Role::Recorder => {
                let out = s.record.clone().unwrap_or_else(|| dir.join("run.mcap"));
                args.extend([
                    "--out".into(),
                    out.display().to_string(),
                    "--class-names".into(),
                    s.class_names.join(","),
                ]);
                for (name, file) in &s.metadata {
                    args.extend(["--meta".into(), format!("{name}={}", file.display())]);
                }
                args.extend([
                    "--meta-at-exit".into(),
                    format!("usage={}", dir.join(USAGE_FILE).display()),
                ]);
            }
        }
        args.extend(node.args.iter().cloned());
        Launch {
            program,
            args,
            params_file,
            env: vec![("VANTAGE_CACHE".into(), s.cache.env_value())],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_builtin_graph_has_every_stage() {
        let g = Graph::builtin();
        for role in Role::ALL {
            // The simulated robot and the recorder; a source and the bridge only when asked.
            let wanted = !matches!(role, Role::Source | Role::Bridge);
            assert_eq!(g.has(role), wanted, "{}", role.name());
        }
        assert_eq!(g.prefix, "vantage");
        assert_eq!(g.robot().role, Role::Pr2sim);
        // --source puts a source in the robot's place; --live adds the bridge, once.
        let mut recorded = SourceSettings {
            from: "/data/bag".into(),
            topic: None,
            world_frame: None,
            to_frame: None,
            hint: cloud::Point::new(0.0, 0.0, 0.0),
            ros2: None,
        };
        let g2 = (g
            .clone()
            .with_source(&recorded)
            .with_live("127.0.0.1:1")
            .with_ros2())
        .with_live("127.0.0.1:2")
        .with_ros2();
        assert_eq!(g2.robot().role, Role::Source);
        assert_eq!(g2.robot().binary, None);
        assert!(!g2.has(Role::Pr2sim));
        let bridges: Vec<_> = g2.nodes.iter().filter(|n| n.role == Role::Bridge).collect();
        assert_eq!(bridges.len(), 1);
        assert_eq!(bridges[0].args, ["--ros2", "--live", "127.0.0.1:2"]);
        assert_eq!(recorded.args()[..2], ["--from", "/data/bag"]);
        // A ROS 2 topic: the bridge crate's source, and every channel out on ROS 2.
        recorded.ros2 = Some(Ros2Source { views: 3 });
        recorded.topic = Some("/camera/points".into());
        let g3 = g.with_source(&recorded);
        assert_eq!(g3.robot().binary.as_deref(), Some("ros2source"));
        let bridge = g3.nodes.iter().find(|n| n.role == Role::Bridge).unwrap();
        assert_eq!(bridge.args, ["--ros2"]);
        let args = recorded.args();
        assert_eq!(args[..2], ["--views", "3"]);
        assert!(!args.iter().any(|a| a == "--from"), "{args:?}");
        assert!(args.windows(2).any(|w| w == ["--topic", "/camera/points"]));
    }

    #[test]
    fn a_graph_has_one_robot() {
        let two = format!("{BUILTIN}\n[[node]]\nrole = \"source\"\n");
        let e = Graph::parse(&two, "g.toml").unwrap_err().to_string();
        assert!(e.contains("one robot"), "{e}");
        let none = BUILTIN.replace("role = \"pr2sim\"", "role = \"bridge\"");
        let e = Graph::parse(&none, "g.toml").unwrap_err().to_string();
        assert!(e.contains("0 nodes with role pr2sim or source"), "{e}");
    }

    #[test]
    fn bad_graphs_say_what_is_wrong() {
        let no_planner = BUILTIN.replace("role = \"planner\"", "role = \"belief\"\nname = \"b2\"");
        let e = Graph::parse(&no_planner, "g.toml").unwrap_err().to_string();
        assert!(e.contains("g.toml") && e.contains("belief"), "{e}");
        let typo = BUILTIN.replace("restart = \"never\"", "restart = \"sometimes\"");
        let e = Graph::parse(&typo, "g.toml").unwrap_err().to_string();
        assert!(e.contains("restart") && e.contains("line"), "{e}");
        let unknown = format!("{BUILTIN}\n[params.planner]\nbogus = 1\n");
        let e = Graph::parse(&unknown, "g.toml").unwrap_err().to_string();
        assert!(e.contains("bogus"), "{e}");
    }

    #[test]
    fn backoff_doubles_up_to_its_cap() {
        let n = &Graph::builtin().nodes[1];
        let ms: Vec<u128> = (0..7).map(|k| n.backoff(k).as_millis()).collect();
        assert_eq!(ms, [200, 400, 800, 1600, 3200, 5000, 5000]);
    }

    #[test]
    fn the_planner_gets_the_rig_and_its_params_parse_back() {
        let s = RunSettings {
            prefix: "p".into(),
            scene: "scene1".into(),
            db: "builtin".into(),
            db_hash: None,
            class_names: vec![],
            seed: 3,
            params: StageParams::default(),
            rig: Rig {
                radius: 1.0,
                head_height: 1.3,
                table_height: 0.75,
            },
            record: None,
            metadata: vec![],
            cache: cache::Location::Off,
            source: None,
        };
        let text = params_text(&s).unwrap();
        let back: StageParams = toml::from_str(&text).unwrap();
        assert_eq!(back.rig, Some(s.rig));
        assert_eq!(back.segmenter, s.params.segmenter);
        assert_eq!(back.pr2, s.params.pr2);
    }
}
