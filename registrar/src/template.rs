//! Templates: each database class as the sensor samples it — virtual scans of the object alone
//! from around the table, each described by FPFH in its own right (a complete model's features
//! do not match a partial view's), over the model's uniform surface points for scoring.

use std::sync::OnceLock;

use cloud::{estimate_normals, voxel_downsample, NearestGrid, Point, VoxelMode};
use nalgebra::Vector3;
use world::scene::{RobotStart, Scene, SceneObject, Table};
use world::{Database, Pr2Params, RobotPose, SimWorld};

use crate::feature_index::FeatureIndex;
use crate::fpfh::{fpfh_at, Fpfh};
use crate::params::RegistrarParams;

/// A cloud reduced to the registrar's voxel, and FPFH (normals toward the sensor) of some of
/// its points.
pub struct Described {
    pub points: Vec<Point>,
    /// Indices into `points` of the described points: every one of a template's view, a
    /// target's SAC-IA keypoints ([`align::keypoints`](crate::align::keypoints)).
    pub keypoints: Vec<usize>,
    /// The FPFH of each keypoint, in their order.
    pub features: Vec<Fpfh>,
}

/// A template's virtual scan as the registrar sees it: every point described.
pub fn describe(points: &[Point], sensor: &Point, params: &RegistrarParams) -> Described {
    describe_some(points, sensor, params, |n| (0..n).collect())
}

/// A target segment as SAC-IA reads it: only its keypoints described (the same features
/// [`describe`] would give them).
pub fn describe_target(points: &[Point], sensor: &Point, params: &RegistrarParams) -> Described {
    describe_some(points, sensor, params, |n| {
        crate::align::keypoints(n, params)
    })
}

fn describe_some(
    points: &[Point],
    sensor: &Point,
    params: &RegistrarParams,
    keypoints_of: impl FnOnce(usize) -> Vec<usize>,
) -> Described {
    let (points, _) = voxel_downsample(points, params.voxel, VoxelMode::Centroid);
    let normals = estimate_normals(&points, params.normal_radius, sensor);
    let keypoints = keypoints_of(points.len());
    let features = fpfh_at(&points, &normals, params.feature_radius, &keypoints);
    Described {
        points,
        keypoints,
        features,
    }
}

/// The dense model's fine grid has nodes twice as far apart as its points' median gap: 38 MiB
/// of grids for the built-in classes instead of 127, for a mean excess distance of a few
/// hundredths of a millimetre (`cloud::NearestGrid::for_surface_scaled`'s tests).
const DENSE_GRID_SCALE: f32 = 2.0;

/// Serialised for the cache of derived data without its feature index, which is laid out
/// again on first use or by [`Template::prepare`].
#[derive(serde::Serialize, serde::Deserialize)]
pub struct Template {
    pub class_index: usize,
    /// The views' points in the object frame (z above the table top) and their features.
    #[serde(with = "cloud::bulk::points")]
    pub view_points: Vec<Point>,
    #[serde(with = "cloud::bulk::f32_arrays")]
    pub features: Vec<Fpfh>,
    #[serde(skip)]
    feature_index: OnceLock<FeatureIndex>,
    /// The model's dense surface points (object frame) and their symmetry labels, for ICP and
    /// the fitness error.
    #[serde(with = "cloud::bulk::points")]
    pub model_points: Vec<Point>,
    pub model_labels: Vec<u8>,
    /// Nearest-point lookups on `model_points` out to the fitness cap (a grid: ICP and the
    /// fitness ask tens of thousands per registration).
    pub model_surface: NearestGrid,
    /// The database's sparser surface points, for the many scores of SAC-IA, out to their
    /// truncation.
    pub coarse_surface: NearestGrid,
    /// How a first view's yaw is searched.
    pub yaw_search: YawSearch,
}

/// How a first view's yaw is searched, by trying several turns about an axis.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum YawSearch {
    /// Symmetric as a whole: every yaw is the same state, ICP from SAC-IA's pose alone.
    None,
    /// A handle about this revolve axis. The belief turns a fit about the axis itself (one
    /// hypothesis per rotation), so the best fit is the class's one record.
    Handle([f32; 2]),
    /// No revolve axis at all (a bunny): a yaw as telling as a handle's, searched about the
    /// footprint's centre (this point). Nothing turns such a fit later, so each distinct fit
    /// is a record of its own (`RegistrarParams::pose_records`).
    Footprint([f32; 2]),
}

impl YawSearch {
    /// The axis turns are tried about, if any.
    pub fn axis(self) -> Option<[f32; 2]> {
        match self {
            Self::None => None,
            Self::Handle(axis) | Self::Footprint(axis) => Some(axis),
        }
    }
}

/// The registrar parameters a template is built from — every one [`Template::build`] and
/// [`describe`] read, and no other: the cache of derived data is keyed by them (a change of the
/// SAC-IA or ICP parameters keeps the templates).
#[derive(serde::Serialize)]
pub struct TemplateShape {
    pub voxel: f32,
    pub normal_radius: f32,
    pub feature_radius: f32,
    pub template_azimuths: usize,
    pub template_torsos: Vec<f32>,
    pub template_voxel: f32,
    pub model_spacing: f32,
    pub truncation: f32,
    pub grid_reach: f32,
}

impl TemplateShape {
    pub fn of(p: &RegistrarParams) -> Self {
        Self {
            voxel: p.voxel,
            normal_radius: p.normal_radius,
            feature_radius: p.feature_radius,
            template_azimuths: p.template_azimuths,
            template_torsos: p.template_torsos.clone(),
            template_voxel: p.template_voxel,
            model_spacing: p.model_spacing,
            truncation: p.truncation,
            grid_reach: p.fitness_cap.max(p.max_correspondence_distance),
        }
    }
}

impl Template {
    /// Renders the class alone on the default table from `template_azimuths` × torso heights.
    pub fn build(db: &Database, class_index: usize, params: &RegistrarParams) -> Self {
        let model = &db.objects[class_index];
        let table = Table::default();
        let scene = Scene {
            name: format!("template {}", model.name),
            table: table.clone(),
            robot: RobotStart::default(),
            objects: vec![SceneObject {
                name: model.name.clone(),
                x: 0.0,
                y: 0.0,
                yaw: 0.0,
                target: true,
            }],
            obstacles: Vec::new(),
        };
        let sim = SimWorld::new(&scene, db, Pr2Params::default())
            .expect("a one-object scene of a database class");
        let lift = Vector3::new(0.0, 0.0, table.height);
        let mut view_points = Vec::new();
        let mut features = Vec::new();
        for a in 0..params.template_azimuths {
            for &torso in &params.template_torsos {
                let theta = std::f32::consts::TAU * a as f32 / params.template_azimuths as f32;
                // A fixed seed per view: templates are the same on every run.
                let scan = sim.scan(
                    RobotPose { theta, torso },
                    (a as u64) << 8 | (torso * 100.0) as u64,
                );
                let own: Vec<Point> = scan
                    .points
                    .iter()
                    .zip(&scan.truth)
                    .filter(|(_, &t)| t == sim.target_id())
                    .map(|(p, _)| Point::from(p.to_vector() - lift))
                    .collect();
                let sensor = Point::from(scan.sensor_pose.translation.vector - lift);
                let d = describe(&own, &sensor, params);
                view_points.extend(d.points);
                features.extend(d.features);
            }
        }
        // Views overlap: keep one described point per `template_voxel` of the merged views (the
        // first view that saw it), so the feature search does not run over every view's copy.
        let (_, keep) = voxel_downsample(&view_points, params.template_voxel, VoxelMode::Centroid);
        let view_points: Vec<Point> = keep.iter().map(|&i| view_points[i]).collect();
        let features: Vec<Fpfh> = keep.iter().map(|&i| features[i]).collect();
        // A denser model than the database's for scores and ICP: with 5 mm between model
        // points, nearest-point pairs snap tangentially and a mug's yaw wanders by degrees.
        // Every sample, hidden or not (unlike the database's points): without the mug handle's
        // ends inside its wall, ICP left 2 of 93 views of the handle 5.0° and 8.1° off
        // (registrar/tests/truth.rs), although a V-HACD duck fitted better.
        let model_points =
            world::sampling::sample_surface(&model.mesh, params.model_spacing, 0x5eed);
        let coarse_surface = NearestGrid::for_surface(&model.points, params.truncation);
        let model_labels = model_points
            .iter()
            .map(|p| {
                coarse_surface
                    .nearest(p)
                    .map_or(0, |(i, _)| model.labels[i])
            })
            .collect();
        let reach = TemplateShape::of(params).grid_reach;
        Self {
            class_index,
            view_points,
            feature_index: OnceLock::from(FeatureIndex::new(&features)),
            features,
            model_surface: NearestGrid::for_surface_scaled(&model_points, reach, DENSE_GRID_SCALE),
            coarse_surface,
            model_points,
            model_labels,
            yaw_search: match model.axis {
                Some(_) if model.symmetric_whole() => YawSearch::None,
                Some(axis) => YawSearch::Handle(axis),
                None => cloud::centroid(&model.points)
                    .map_or(YawSearch::None, |c| YawSearch::Footprint([c.x, c.y])),
            },
        }
    }

    /// Whether a template read back is the one of class `class_index` (`object`) and its parts
    /// agree in size: the registrar indexes each by the others.
    pub fn check(&self, class_index: usize, object: &world::ObjectModel) -> Result<(), String> {
        let sizes = [
            (
                self.features.len(),
                self.view_points.len(),
                "features for view points",
            ),
            (
                self.model_labels.len(),
                self.model_points.len(),
                "labels for model points",
            ),
            (
                self.model_surface.len(),
                self.model_points.len(),
                "grid points for model points",
            ),
            (
                self.coarse_surface.len(),
                object.points.len(),
                "coarse grid points for the class's",
            ),
        ];
        if self.class_index != class_index {
            return Err(format!(
                "the template of class {} in place {class_index}",
                self.class_index
            ));
        }
        match sizes.iter().find(|(a, b, _)| a != b) {
            Some((a, b, what)) => Err(format!("{}: {a} {what} {b}", object.name)),
            None => Ok(()),
        }
    }

    /// Lays out what a template read back lacks (its feature index), so that its first
    /// registration costs no more than any other.
    pub fn prepare(&self) {
        self.index();
    }

    fn index(&self) -> &FeatureIndex {
        self.feature_index
            .get_or_init(|| FeatureIndex::new(&self.features))
    }

    /// Indices of the `k` view points whose features are nearest `f` (squared Euclidean
    /// distance, nearest first, the lower index first among equals; a feature at no finite
    /// distance is none): [`FeatureIndex::nearest`], an exact search that a KD-tree's
    /// neighbours match (`tests::the_index_finds_the_kd_trees_neighbours`).
    pub fn feature_neighbours(&self, f: &Fpfh, k: usize) -> Vec<usize> {
        self.index().nearest(f, k)
    }
}

#[cfg(test)]
mod tests {
    use kiddo::{ImmutableKdTree, SquaredEuclidean};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::*;
    use crate::fpfh::FPFH_LEN;

    /// FPFH-like histograms: non-negative bins, three groups of eleven summing to 100 each.
    fn histograms(n: usize, rng: &mut ChaCha8Rng) -> Vec<Fpfh> {
        (0..n)
            .map(|_| {
                let mut f = [0.0f32; FPFH_LEN];
                for group in f.chunks_mut(FPFH_LEN / 3) {
                    let raw: Vec<f32> = group.iter().map(|_| rng.random::<f32>().powi(3)).collect();
                    let sum: f32 = raw.iter().sum();
                    for (g, r) in group.iter_mut().zip(raw) {
                        *g = 100.0 * r / sum;
                    }
                }
                f
            })
            .collect()
    }

    #[test]
    fn the_index_finds_the_kd_trees_neighbours() {
        let mut rng = ChaCha8Rng::seed_from_u64(33);
        for n in [1, 7, 8, 9, 300, 4107] {
            let features = histograms(n, &mut rng);
            let index = FeatureIndex::new(&features);
            let tree: ImmutableKdTree<f32, FPFH_LEN> =
                ImmutableKdTree::new_from_slice(&features).unwrap();
            for q in histograms(50, &mut rng) {
                for k in [1, 8, 24] {
                    let ours = index.nearest(&q, k);
                    let theirs: Vec<usize> = tree
                        .query(&q)
                        .nearest_n::<SquaredEuclidean<f32>>(std::num::NonZeroUsize::new(k).unwrap())
                        .execute()
                        .into_iter()
                        .map(|r| r.item as usize)
                        .collect();
                    assert_eq!(ours, theirs, "n {n}, k {k}");
                }
            }
        }
        assert!(FeatureIndex::new(&[])
            .nearest(&[0.0; FPFH_LEN], 5)
            .is_empty());
        // Exact ties go to the lower index; a feature with a NaN is never a neighbour.
        let mut features = vec![[1.0f32; FPFH_LEN]; 12];
        features[3] = [0.0; FPFH_LEN];
        features[9] = [0.0; FPFH_LEN];
        features[5][0] = f32::NAN;
        let index = FeatureIndex::new(&features);
        assert_eq!(index.nearest(&[0.0; FPFH_LEN], 3), [3, 9, 0]);
        let all = index.nearest(&[0.0; FPFH_LEN], 20);
        assert_eq!(all.len(), 11);
        assert!(!all.contains(&5));
    }
}
