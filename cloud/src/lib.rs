//! Point-cloud kernel: points, KD-tree, nearest-point grid, fixed-radius grid, voxel grid,
//! normals, table-frame poses, planar footprints, obstacle primitives with exact ray
//! intersection, points indexed by their direction from an eye, and PCD/PLY I/O.
//!
//! Everything here is pure computation over plain data; the only I/O is the file readers and
//! writers in [`io`], which take a path and report errors that name it.

pub mod bulk;
pub mod io;
pub mod kdtree;
pub mod nearest_grid;
pub mod normals;
pub mod planar;
pub mod point;
pub mod pose;
pub mod primitives;
pub mod radius_grid;
pub mod sight;
pub mod voxel;

pub use kdtree::KdTree;
pub use nearest_grid::NearestGrid;
pub use normals::estimate_normals;
pub use point::{bounds, centroid, floor_i32, Point};
pub use pose::Pose2;
pub use primitives::{Occluders, Primitive};
pub use radius_grid::RadiusGrid;
pub use voxel::{voxel_downsample, VoxelGrid, VoxelMode};
