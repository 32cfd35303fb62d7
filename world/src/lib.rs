//! The world: the object database, scenes and the simulated PR2 with its depth camera.

pub mod builtin;
pub mod database;
pub mod error;
pub mod grasp;
pub mod mesh;
pub mod mesh_io;
pub mod random_scene;
pub mod sampling;
pub mod scene;
pub mod sim;
pub mod symmetry;
pub mod truth;

pub use database::{Database, DatabaseParams, ObjectModel};
pub use error::WorldError;
pub use scene::{builtin_scene, Scene, BUILTIN_SCENES};
pub use sim::{Pr2Params, Rig, RobotPose, Scan, SimWorld};
