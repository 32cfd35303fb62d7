//! Scenes: a table, the robot's start, database objects (one of them the target) and plain
//! obstacle shapes, as the scene TOML of DESIGN §4.

use std::path::Path;

use std::f32::consts::FRAC_PI_2;

use cloud::Pose2;
use serde::{Deserialize, Serialize};

use crate::database::{Database, ObjectModel};
use crate::error::WorldError;
use crate::mesh::{cuboid, cylinder, sphere, Mesh};

/// Highest torso position of the PR2 (m).
pub const TORSO_MAX: f32 = 0.33;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Table {
    /// Extent along x and y (m).
    pub size: [f32; 2],
    /// Height of the top above the floor (m).
    pub height: f32,
}

impl Default for Table {
    fn default() -> Self {
        Self {
            size: [1.2, 0.8],
            height: 0.75,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotStart {
    /// Radius of the base circle around the table centre (m).
    pub radius: f32,
    /// Start angle on that circle (rad).
    pub theta: f32,
    /// Start torso height, 0 … 0.33 m.
    pub torso: f32,
}

impl Default for RobotStart {
    fn default() -> Self {
        Self {
            radius: 1.0,
            theta: 0.0,
            torso: 0.1,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneObject {
    pub name: String,
    pub x: f32,
    pub y: f32,
    #[serde(default)]
    pub yaw: f32,
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub target: bool,
}

impl SceneObject {
    pub fn pose(&self) -> Pose2 {
        Pose2::new(self.x, self.y, self.yaw)
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ShapeKind {
    Box,
    Cylinder,
    Sphere,
}

/// A plain shape standing on the table. Which size fields apply depends on `shape`:
/// box: `size = [x, y, z]`; cylinder: `radius`, `height`; sphere: `radius`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Obstacle {
    pub shape: ShapeKind,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub size: Option<[f32; 3]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radius: Option<f32>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub height: Option<f32>,
    pub x: f32,
    pub y: f32,
    #[serde(default)]
    pub yaw: f32,
}

/// An obstacle's shape with its sizes checked.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Shape {
    Box { size: [f32; 3] },
    Cylinder { radius: f32, height: f32 },
    Sphere { radius: f32 },
}

impl Obstacle {
    pub fn pose(&self) -> Pose2 {
        Pose2::new(self.x, self.y, self.yaw)
    }

    /// The shape, or what is missing or wrong in its fields.
    pub fn shape(&self) -> Result<Shape, String> {
        let positive = |name: &str, v: Option<f32>| -> Result<f32, String> {
            match v {
                Some(v) if v.is_finite() && v > 0.0 => Ok(v),
                Some(v) => Err(format!("{name} must be positive, got {v}")),
                None => Err(format!("a {:?} obstacle needs {name}", self.shape).to_lowercase()),
            }
        };
        Ok(match self.shape {
            ShapeKind::Box => {
                let size = self.size.ok_or("a box obstacle needs size = [x, y, z]")?;
                for (axis, v) in ["x", "y", "z"].iter().zip(size) {
                    positive(&format!("size.{axis}"), Some(v))?;
                }
                Shape::Box { size }
            }
            ShapeKind::Cylinder => Shape::Cylinder {
                radius: positive("radius", self.radius)?,
                height: positive("height", self.height)?,
            },
            ShapeKind::Sphere => Shape::Sphere {
                radius: positive("radius", self.radius)?,
            },
        })
    }
}

impl Shape {
    /// The shape as a closed mesh in its own frame, resting on z = 0.
    pub fn mesh(&self) -> Mesh {
        match *self {
            Shape::Box { size } => cuboid(size),
            Shape::Cylinder { radius, height } => cylinder(radius, height, 48),
            Shape::Sphere { radius } => sphere(radius, 48),
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// A name for reports; the file stem when loaded from a file.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub name: String,
    #[serde(default)]
    pub table: Table,
    #[serde(default)]
    pub robot: RobotStart,
    #[serde(default, rename = "object")]
    pub objects: Vec<SceneObject>,
    #[serde(default, rename = "obstacle")]
    pub obstacles: Vec<Obstacle>,
}

impl Scene {
    pub fn from_toml(text: &str, origin: &str) -> Result<Self, WorldError> {
        toml::from_str(text).map_err(|e| WorldError::invalid(origin, e.to_string()))
    }

    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a scene always serialises")
    }

    /// Reads and validates a scene file against the database.
    pub fn load(path: &Path, db: &Database) -> Result<Self, WorldError> {
        let origin = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| cloud::io::FileError::io(path, e))?;
        let mut scene = Self::from_toml(&text, &origin)?;
        if scene.name.is_empty() {
            scene.name = path
                .file_stem()
                .and_then(|s| s.to_str())
                .unwrap_or("scene")
                .to_string();
        }
        scene
            .validate(db)
            .map_err(|what| WorldError::invalid(&origin, what))?;
        Ok(scene)
    }

    /// A built-in scene by name, or a scene file.
    pub fn resolve(spec: &str, db: &Database) -> Result<Self, WorldError> {
        match builtin_scene(spec) {
            Some(s) => {
                s.validate(db)
                    .map_err(|what| WorldError::invalid(format!("built-in scene {spec}"), what))?;
                Ok(s)
            }
            None if Path::new(spec).exists() => Self::load(Path::new(spec), db),
            None => Err(WorldError::invalid(
                spec,
                format!(
                    "neither a file nor a built-in scene ({})",
                    BUILTIN_SCENES.join(", ")
                ),
            )),
        }
    }

    /// The centre of an object of this class standing at (x, y) on the table: where a user
    /// points at it, and where the next scan's hint goes once the belief has placed it.
    pub fn centre_on_table(&self, object: &ObjectModel, x: f32, y: f32) -> cloud::Point {
        cloud::Point::new(x, y, self.table.height + object.height() / 2.0)
    }

    /// The next scan's hint once the belief has placed the target as class `class_index` of
    /// `db` at `pose`: that state's centre; `None` for a class `db` does not have.
    pub fn hint_at(
        &self,
        db: &Database,
        class_index: usize,
        pose: &cloud::Pose2,
    ) -> Option<cloud::Point> {
        let object = db.objects.get(class_index)?;
        Some(self.centre_on_table(object, pose.x, pose.y))
    }

    /// Where a user points at the target: its true centre (the simulator knows it); on the
    /// table top if its class is not in `db`.
    pub fn target_hint(&self, db: &Database) -> cloud::Point {
        let t = self.target();
        match db.get(&t.name) {
            Some(object) => self.centre_on_table(object, t.x, t.y),
            None => cloud::Point::new(t.x, t.y, self.table.height),
        }
    }

    pub fn target_index(&self) -> Option<usize> {
        self.objects.iter().position(|o| o.target)
    }

    pub fn target(&self) -> &SceneObject {
        &self.objects[self.target_index().expect("a validated scene has a target")]
    }

    /// Checks what the TOML types cannot: exactly one target, known names, sizes, ranges.
    pub fn validate(&self, db: &Database) -> Result<(), String> {
        let finite = |name: &str, v: f32| {
            if v.is_finite() {
                Ok(())
            } else {
                Err(format!("{name} is not finite"))
            }
        };
        if !(self.table.size.iter().all(|s| s.is_finite() && *s > 0.0)) {
            return Err(format!(
                "table.size must be positive, got {:?}",
                self.table.size
            ));
        }
        if !(self.table.height.is_finite() && self.table.height > 0.0) {
            return Err(format!(
                "table.height must be positive, got {}",
                self.table.height
            ));
        }
        let half_diag = self.table.size[0].hypot(self.table.size[1]) / 2.0;
        if !(self.robot.radius.is_finite() && self.robot.radius > half_diag) {
            return Err(format!(
                "robot.radius must exceed half the table's diagonal ({half_diag:.3} m) so the base circle clears the table, got {}",
                self.robot.radius
            ));
        }
        finite("robot.theta", self.robot.theta)?;
        if !(0.0..=TORSO_MAX).contains(&self.robot.torso) {
            return Err(format!(
                "robot.torso must be within 0 … {TORSO_MAX} m, got {}",
                self.robot.torso
            ));
        }
        let targets = self.objects.iter().filter(|o| o.target).count();
        if targets != 1 {
            return Err(format!(
                "exactly one object must have target = true, found {targets}"
            ));
        }
        for (i, o) in self.objects.iter().enumerate() {
            if db.get(&o.name).is_none() {
                return Err(format!(
                    "object {} has name {:?}, which is not in the database ({})",
                    i + 1,
                    o.name,
                    db.names().join(", ")
                ));
            }
            for (f, v) in [("x", o.x), ("y", o.y), ("yaw", o.yaw)] {
                finite(&format!("object {} {f}", i + 1), v)?;
            }
        }
        for (i, ob) in self.obstacles.iter().enumerate() {
            ob.shape().map_err(|e| format!("obstacle {}: {e}", i + 1))?;
            for (f, v) in [("x", ob.x), ("y", ob.y), ("yaw", ob.yaw)] {
                finite(&format!("obstacle {} {f}", i + 1), v)?;
            }
        }
        Ok(())
    }
}

/// Names of the built-in scenes, in order; the first is the default of `vantage run`.
pub const BUILTIN_SCENES: [&str; 4] = ["scene1", "scene2", "scene3", "scene4"];

fn object(name: &str, x: f32, y: f32, yaw: f32, target: bool) -> SceneObject {
    SceneObject {
        name: name.into(),
        x,
        y,
        yaw,
        target,
    }
}

fn boxed(size: [f32; 3], x: f32, y: f32, yaw: f32) -> Obstacle {
    Obstacle {
        shape: ShapeKind::Box,
        size: Some(size),
        radius: None,
        height: None,
        x,
        y,
        yaw,
    }
}

fn can(radius: f32, height: f32, x: f32, y: f32) -> Obstacle {
    Obstacle {
        shape: ShapeKind::Cylinder,
        size: None,
        radius: Some(radius),
        height: Some(height),
        x,
        y,
        yaw: 0.0,
    }
}

/// The four built-in scenes, in the spirit of the paper's Fig. 6–8. The robot starts at
/// θ = 0, i.e. on the +x side of the table, looking toward −x.
pub fn builtin_scene(name: &str) -> Option<Scene> {
    let mut s = Scene {
        name: name.to_string(),
        table: Table::default(),
        robot: RobotStart::default(),
        objects: Vec::new(),
        obstacles: Vec::new(),
    };
    match name {
        // A frying pan whose handle (pointing to +y) hides behind a tall box from the start
        // pose, beside a bowl: pan and bowl both fit the first view.
        "scene1" => {
            s.objects = vec![
                object("frying_pan", 0.0, 0.0, FRAC_PI_2, true),
                object("bowl", -0.05, -0.27, 0.0, false),
            ];
            s.obstacles = vec![boxed([0.08, 0.22, 0.30], 0.14, 0.24, 0.0)];
        }
        // A mug whose handle hides behind a can, beside a drinking glass.
        "scene2" => {
            s.objects = vec![
                object("mug", 0.0, 0.0, FRAC_PI_2, true),
                object("drinking_glass", 0.05, -0.16, 0.0, false),
            ];
            s.obstacles = vec![can(0.035, 0.16, 0.07, 0.075)];
        }
        // A saucepan behind a long box, its handle to the side: with the torso down only a
        // sliver of the rim shows; the torso must rise to see over the box and find the handle.
        "scene3" => {
            s.robot.torso = 0.0;
            s.objects = vec![
                object("saucepan", -0.15, -0.05, FRAC_PI_2, true),
                object("plate", -0.25, 0.25, 0.0, false),
            ];
            s.obstacles = vec![boxed([0.08, 0.40, 0.15], 0.05, 0.0, 0.0)];
        }
        // A mug behind a low box with its handle to the side, a bowl beside: seen over the box
        // only from a raised torso.
        "scene4" => {
            s.robot.torso = 0.0;
            s.objects = vec![
                object("mug", -0.2, 0.0, FRAC_PI_2, true),
                object("bowl", -0.1, -0.25, 0.0, false),
            ];
            s.obstacles = vec![boxed([0.06, 0.25, 0.12], -0.05, 0.03, 0.0)];
        }
        _ => return None,
    }
    Some(s)
}
