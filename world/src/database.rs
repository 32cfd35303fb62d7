//! The object database: built-in kitchen objects, or users' meshes listed in a TOML manifest.

use std::f32::consts::FRAC_PI_2;
use std::path::{Path, PathBuf};

use cloud::Point;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::builtin::{builtin_mesh, BUILTIN_NAMES};
use crate::error::WorldError;
use crate::grasp::{generate_grasps, Grasp, GraspKind};
use crate::mesh::Mesh;
use crate::mesh_io::read_mesh;
use crate::sampling::sample_outer_surface;
use crate::symmetry::{find_revolve_axis, revolve_labels, SymmetryParams, ASYMMETRIC, REVOLVE};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DatabaseParams {
    /// Mean spacing of the model's surface points (m): 5 mm, finer than any feature the
    /// registrar or the belief resolve, coarse enough for a few thousand points per object.
    pub sample_spacing: f32,
    /// Extent (m) of an object the robot can grasp off a table: its largest side at least
    /// `object_size[0]`, at most `object_size[1]`, and its height at least `min_height`. A mesh
    /// outside them is most often in other units (millimetres: a mug 95 m high) or upright on
    /// the wrong axis (a sheet), and sampling a 95 m mug at 5 mm would not end.
    pub object_size: [f32; 2],
    pub min_height: f32,
    pub symmetry: SymmetryParams,
}

impl Default for DatabaseParams {
    fn default() -> Self {
        Self {
            sample_spacing: 0.005,
            object_size: [0.01, 1.0],
            min_height: 0.005,
            symmetry: SymmetryParams::default(),
        }
    }
}

/// One object class: its mesh in the object frame (resting on z = 0), its surface points with
/// a symmetry label each, and its grasps.
#[derive(Debug, Serialize, Deserialize)]
pub struct ObjectModel {
    pub name: String,
    pub mesh: Mesh,
    pub points: Vec<Point>,
    /// Per point: [`ASYMMETRIC`] or [`REVOLVE`].
    pub labels: Vec<u8>,
    /// Position (x, y) of the vertical revolve-symmetry axis, if the object has one.
    pub axis: Option<[f32; 2]>,
    pub grasps: Vec<Grasp>,
}

impl ObjectModel {
    /// Whether its parts agree in size (a label per point, triangles of existing vertices):
    /// what a model read back from a file must show before anything indexes it.
    pub fn check(&self) -> Result<(), String> {
        let n = self.mesh.vertices.len();
        if self.labels.len() != self.points.len() {
            return Err(format!(
                "{}: {} labels for {} points",
                self.name,
                self.labels.len(),
                self.points.len()
            ));
        }
        if let Some(t) = self
            .mesh
            .triangles
            .iter()
            .find(|t| t.iter().any(|&v| v as usize >= n))
        {
            return Err(format!("{}: a triangle {t:?} of {n} vertices", self.name));
        }
        Ok(())
    }

    /// Builds the model from a mesh already in the object frame.
    /// `axis`: `Some(Some(xy))` uses that axis, `Some(None)` declares no symmetry, `None` finds
    /// the axis from the mesh.
    pub fn from_mesh(
        name: &str,
        mesh: Mesh,
        axis: Option<Option<[f32; 2]>>,
        grasps: Vec<Grasp>,
        params: &DatabaseParams,
    ) -> Result<Self, WorldError> {
        check_extent(&mesh, params).map_err(|what| WorldError::invalid(name, what))?;
        let shape = mesh
            .to_trimesh()
            .ok_or_else(|| WorldError::invalid(name, "the mesh is not a valid triangle mesh"))?;
        // The seed is fixed so that the same mesh always gives the same model.
        let points = sample_outer_surface(&mesh, &shape, params.sample_spacing, 0x5eed);
        if points.is_empty() {
            return Err(WorldError::invalid(
                name,
                "the mesh has no surface that can be seen from outside it",
            ));
        }
        let axis = match axis {
            Some(given) => given,
            None => find_revolve_axis(&shape, &points, &params.symmetry).map(|(a, _)| a),
        };
        let labels = match axis {
            Some(a) => revolve_labels(&shape, &points, a, &params.symmetry),
            None => vec![ASYMMETRIC; points.len()],
        };
        let grasps = if grasps.is_empty() {
            generate_grasps(&points, &labels, axis)
        } else {
            grasps
        };
        Ok(Self {
            name: name.to_string(),
            mesh,
            points,
            labels,
            axis,
            grasps,
        })
    }

    /// Every surface point is symmetric: all rotations about the axis are the same state.
    pub fn symmetric_whole(&self) -> bool {
        self.labels.iter().all(|&l| l == REVOLVE)
    }

    /// Radius of the footprint about the origin of the object frame.
    pub fn footprint_radius(&self) -> f32 {
        self.mesh
            .vertices
            .iter()
            .map(|v| v.x.hypot(v.y))
            .fold(0.0, f32::max)
    }

    pub fn height(&self) -> f32 {
        self.mesh.vertices.iter().map(|v| v.z).fold(0.0, f32::max)
    }
}

#[derive(Debug, Serialize, Deserialize)]
pub struct Database {
    pub objects: Vec<ObjectModel>,
    /// Where it came from: "builtin" or the manifest's path.
    pub origin: String,
}

impl Database {
    /// A hash of what the stages use of the database (every class's name, mesh, surface points
    /// and their symmetry labels), as 16 hex digits: two databases with the same hash give the
    /// same templates and models. FNV-1a over the bytes, stable across builds and machines.
    pub fn content_hash(&self) -> String {
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        let mut eat = |bytes: &[u8]| {
            for &b in bytes {
                h = (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3);
            }
        };
        for o in &self.objects {
            eat(o.name.as_bytes());
            eat(&[0]);
            for v in &o.mesh.vertices {
                v.iter().for_each(|c| eat(&c.to_le_bytes()));
            }
            for t in &o.mesh.triangles {
                t.iter().for_each(|i| eat(&i.to_le_bytes()));
            }
            for p in &o.points {
                [p.x, p.y, p.z].iter().for_each(|c| eat(&c.to_le_bytes()));
            }
            eat(&o.labels);
        }
        format!("{h:016x}")
    }

    /// Where it came from as a path that means the same from any folder: "builtin", or the
    /// manifest's absolute path.
    pub fn absolute_origin(&self) -> String {
        if self.origin == "builtin" {
            return self.origin.clone();
        }
        std::path::absolute(&self.origin)
            .map_or_else(|_| self.origin.clone(), |p| p.display().to_string())
    }

    /// The six built-in kitchen objects. Their axis is the z axis by construction.
    pub fn builtin() -> Self {
        let params = DatabaseParams::default();
        let objects = BUILTIN_NAMES
            .iter()
            .map(|name| {
                let mesh = builtin_mesh(name).expect("every built-in name has a mesh");
                ObjectModel::from_mesh(name, mesh, Some(Some([0.0, 0.0])), Vec::new(), &params)
                    .expect("built-in meshes are valid")
            })
            .collect();
        Self {
            objects,
            origin: "builtin".into(),
        }
    }

    /// `builtin`, or the path of a manifest.
    pub fn load(spec: &str) -> Result<Self, WorldError> {
        if spec == "builtin" {
            Ok(Self::builtin())
        } else {
            Self::from_manifest(Path::new(spec), &DatabaseParams::default())
        }
    }

    /// What `load(spec)` builds from, as bytes that change whenever its result may: "builtin",
    /// or the manifest's text and the content of each mesh file it lists. Read, not
    /// parsed: a cache of what is derived from the database is keyed by it.
    pub fn source(spec: &str) -> Result<Vec<u8>, WorldError> {
        if spec == "builtin" {
            return Ok(b"builtin".to_vec());
        }
        let path = Path::new(spec);
        let text = std::fs::read_to_string(path).map_err(|e| cloud::io::FileError::io(path, e))?;
        let manifest: Manifest =
            toml::from_str(&text).map_err(|e| WorldError::invalid(spec, e.to_string()))?;
        let dir = path.parent().unwrap_or(Path::new("."));
        let mut bytes = text.into_bytes();
        for entry in &manifest.object {
            let mesh = dir.join(&entry.mesh);
            let content = std::fs::read(&mesh).map_err(|e| cloud::io::FileError::io(&mesh, e))?;
            bytes.extend_from_slice(&(content.len() as u64).to_le_bytes());
            bytes.extend_from_slice(&content);
        }
        Ok(bytes)
    }

    pub fn from_manifest(path: &Path, params: &DatabaseParams) -> Result<Self, WorldError> {
        let origin = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| cloud::io::FileError::io(path, e))?;
        let manifest: Manifest =
            toml::from_str(&text).map_err(|e| WorldError::invalid(&origin, e.to_string()))?;
        if manifest.object.is_empty() {
            return Err(WorldError::invalid(
                &origin,
                "the manifest lists no [[object]]",
            ));
        }
        let dir = path.parent().unwrap_or(Path::new("."));
        let mut objects: Vec<ObjectModel> = Vec::new();
        for (i, entry) in manifest.object.iter().enumerate() {
            let at = |what: String| {
                WorldError::invalid(
                    &origin,
                    format!("object {} ({:?}): {what}", i + 1, entry.name),
                )
            };
            if objects.iter().any(|o| o.name == entry.name) {
                return Err(at("the name is used twice".into()));
            }
            if !(entry.scale.is_finite() && entry.scale > 0.0) {
                return Err(at(format!("scale must be positive, got {}", entry.scale)));
            }
            let raw = read_mesh(&dir.join(&entry.mesh))?;
            let mesh = to_object_frame(&raw, entry.up, entry.scale);
            let axis = match &entry.symmetry_axis {
                SymmetryAxis::Find(true) => None,
                SymmetryAxis::Find(false) => Some(None),
                // The given position is in the mesh frame: carry it through `up` and `scale`.
                SymmetryAxis::At(xy) => {
                    let p = up_rotation(entry.up) * Vector3::new(xy[0], xy[1], 0.0) * entry.scale;
                    Some(Some([p.x, p.y]))
                }
            };
            let grasps = entry
                .grasp
                .iter()
                .map(|g| Grasp {
                    pose: Isometry3::from_parts(
                        Translation3::new(g.position[0], g.position[1], g.position[2]),
                        UnitQuaternion::from_euler_angles(g.rpy[0], g.rpy[1], g.rpy[2]),
                    ),
                    kind: GraspKind::Manifest,
                })
                .collect();
            objects.push(
                // The model names itself in its errors; here the object's place says which.
                ObjectModel::from_mesh(&entry.name, mesh, axis, grasps, params).map_err(
                    |e| match e {
                        WorldError::Invalid { what, .. } => at(what),
                        other => other,
                    },
                )?,
            );
        }
        Ok(Self { objects, origin })
    }

    pub fn get(&self, name: &str) -> Option<&ObjectModel> {
        self.objects.iter().find(|o| o.name == name)
    }

    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.objects.iter().position(|o| o.name == name)
    }

    pub fn names(&self) -> Vec<&str> {
        self.objects.iter().map(|o| o.name.as_str()).collect()
    }
}

/// Whether a mesh in the object frame has the size and place of an object on a table
/// (`DatabaseParams::object_size`, `min_height`), and its origin on or near it; else what is
/// wrong and what likely fixes it. Only vertices that some triangle uses count.
fn check_extent(mesh: &Mesh, params: &DatabaseParams) -> Result<(), String> {
    let mut lo = [f32::INFINITY; 3];
    let mut hi = [f32::NEG_INFINITY; 3];
    for &i in mesh.triangles.iter().flatten() {
        let Some(v) = mesh.vertices.get(i as usize) else {
            continue;
        };
        for k in 0..3 {
            lo[k] = lo[k].min(v[k]);
            hi[k] = hi[k].max(v[k]);
        }
    }
    if !lo.iter().chain(&hi).all(|c| c.is_finite()) {
        return Err("the mesh has no triangles".into());
    }
    let size = [hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]];
    let largest = size.iter().copied().fold(0.0f32, f32::max);
    let [min_size, max_size] = params.object_size;
    let extent = format!(
        "it is {} × {} × {} m (x, y, z after `scale` and `up`)",
        metres(size[0]),
        metres(size[1]),
        metres(size[2])
    );
    if largest > max_size {
        // The unit that brings it nearest a typical object (15 cm across), on a log scale.
        let units = [
            (0.001, "millimetres"),
            (0.01, "centimetres"),
            (0.0254, "inches"),
        ];
        let typical = 0.15f32;
        let hint = units
            .iter()
            .filter(|(f, _)| (min_size..=max_size).contains(&(largest * f)))
            .min_by(|a, b| {
                let off = |f: f32| (largest * f / typical).ln().abs();
                off(a.0).total_cmp(&off(b.0))
            })
            .map_or("`scale` shrinks it".to_string(), |(f, unit)| {
                format!(
                    "if the mesh is in {unit}, multiply `scale` by {f} (it is then {} m across)",
                    metres(largest * f)
                )
            });
        return Err(format!(
            "{extent}, larger than the {max_size} m an object on a table can be: {hint}"
        ));
    }
    if largest < min_size {
        return Err(format!(
            "{extent}, smaller than the {min_size} m an object to grasp must be: is `scale` \
             applied to a mesh already in metres?"
        ));
    }
    if size[2] < params.min_height {
        return Err(format!(
            "{extent}: {:.1} mm high, a flat sheet. Is `up` the axis that points up when it \
             rests on the table?",
            size[2] * 1e3
        ));
    }
    // Poses are of the mesh's origin: far off the object, a pose says little of where the
    // object is, and the placement of scenes (which keeps objects their radius apart) fails.
    let centre = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0];
    let offset = centre[0].hypot(centre[1]);
    if offset > largest {
        return Err(format!(
            "{extent}, and its origin lies {offset:.3} m from its footprint's centre: poses are \
             of the origin, so move it onto the object (its footprint's centre, say)"
        ));
    }
    Ok(())
}

/// A length for a message: three significant digits, whatever its size.
fn metres(x: f32) -> String {
    if x == 0.0 {
        return "0".into();
    }
    let digits = (2 - x.abs().max(1e-9).log10().floor() as i32).max(0) as usize;
    format!("{x:.digits$}")
}

/// The mesh axis that points up when the object rests on the table.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum UpAxis {
    #[serde(rename = "x")]
    X,
    #[serde(rename = "y")]
    Y,
    #[default]
    #[serde(rename = "z")]
    Z,
    #[serde(rename = "-x")]
    NegX,
    #[serde(rename = "-y")]
    NegY,
    #[serde(rename = "-z")]
    NegZ,
}

/// The rotation that turns the mesh's `up` axis into +z.
pub fn up_rotation(up: UpAxis) -> UnitQuaternion<f32> {
    match up {
        UpAxis::Z => UnitQuaternion::identity(),
        UpAxis::NegZ => UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f32::consts::PI),
        UpAxis::Y => UnitQuaternion::from_axis_angle(&Vector3::x_axis(), FRAC_PI_2),
        UpAxis::NegY => UnitQuaternion::from_axis_angle(&Vector3::x_axis(), -FRAC_PI_2),
        UpAxis::X => UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -FRAC_PI_2),
        UpAxis::NegX => UnitQuaternion::from_axis_angle(&Vector3::y_axis(), FRAC_PI_2),
    }
}

/// The object frame of DESIGN §4: the mesh frame after `up` and `scale`, moved only along z so
/// that the object rests on z = 0. Nothing re-centres the mesh.
pub fn to_object_frame(mesh: &Mesh, up: UpAxis, scale: f32) -> Mesh {
    let rot = up_rotation(up);
    let mut out = Mesh {
        vertices: mesh.vertices.iter().map(|v| rot * (v * scale)).collect(),
        triangles: mesh.triangles.clone(),
    };
    let min_z = out
        .vertices
        .iter()
        .map(|v| v.z)
        .fold(f32::INFINITY, f32::min);
    for v in &mut out.vertices {
        v.z -= min_z;
    }
    out
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Manifest {
    #[serde(default)]
    object: Vec<ManifestObject>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ManifestObject {
    name: String,
    mesh: PathBuf,
    #[serde(default = "one")]
    scale: f32,
    #[serde(default)]
    up: UpAxis,
    #[serde(default)]
    symmetry_axis: SymmetryAxis,
    #[serde(default)]
    grasp: Vec<ManifestGrasp>,
}

fn one() -> f32 {
    1.0
}

/// `true` (the default): find the axis from the mesh; `false`: no symmetry; `[x, y]`: the axis's
/// position in the mesh frame.
#[derive(Deserialize)]
#[serde(untagged)]
enum SymmetryAxis {
    Find(bool),
    At([f32; 2]),
}

impl Default for SymmetryAxis {
    fn default() -> Self {
        SymmetryAxis::Find(true)
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ManifestGrasp {
    position: [f32; 3],
    #[serde(default)]
    rpy: [f32; 3],
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_manifest_is_named_by_its_absolute_path_and_its_content() {
        let rel = Database {
            objects: Vec::new(),
            origin: "dbs/kitchen.toml".into(),
        };
        let here = std::env::current_dir().unwrap();
        assert_eq!(
            rel.absolute_origin(),
            here.join("dbs/kitchen.toml").display().to_string()
        );
        let builtin = Database::builtin();
        assert_eq!(builtin.absolute_origin(), "builtin");
        assert_eq!(builtin.content_hash(), Database::builtin().content_hash());
        let mut fewer = Database::builtin();
        fewer.objects.pop();
        assert_ne!(fewer.content_hash(), builtin.content_hash());
        assert_ne!(rel.content_hash(), builtin.content_hash());
    }
}
