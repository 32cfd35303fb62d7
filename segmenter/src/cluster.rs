//! Euclidean clustering of voxel centroids over a fixed-radius grid: connected components of
//! the graph that links centroids closer than the tolerance, and the parting of a cluster at gaps.

use cloud::planar::min_area_rect;
use cloud::{KdTree, Point, RadiusGrid};
use rayon::prelude::*;

/// Lists kept one after another in one vector, list i at `items[offsets[i]..offsets[i + 1]]`:
/// tens of thousands of short lists (a voxel's neighbours) without as many allocations.
pub(crate) struct FlatLists<T> {
    offsets: Vec<usize>,
    items: Vec<T>,
}

impl<T> FlatLists<T> {
    pub(crate) fn with_capacity(lists: usize) -> Self {
        let mut offsets = Vec::with_capacity(lists + 1);
        offsets.push(0);
        Self {
            offsets,
            items: Vec::new(),
        }
    }

    /// Appends the next list, which `fill` pushes onto the end of the items; returns it, to be
    /// reordered in place.
    pub(crate) fn push_with(&mut self, fill: impl FnOnce(&mut Vec<T>)) -> &mut [T] {
        let start = self.items.len();
        fill(&mut self.items);
        self.offsets.push(self.items.len());
        &mut self.items[start..]
    }

    /// Appends every list of `other`, in order.
    fn append(&mut self, other: FlatLists<T>) {
        let base = self.items.len();
        self.offsets
            .extend(other.offsets[1..].iter().map(|&o| base + o));
        self.items.extend(other.items);
    }

    pub(crate) fn get(&self, i: usize) -> &[T] {
        &self.items[self.offsets[i]..self.offsets[i + 1]]
    }
}

/// Each point's neighbours within `radius` (itself included), found once and shared by the
/// clustering, the gap split and the convexity split, each of which links at most this far.
pub struct Neighbours {
    pub radius: f32,
    lists: FlatLists<u32>,
}

/// Points per parallel piece of [`Neighbours::new`]: each piece fills lists of its own.
const NEIGHBOURS_CHUNK: usize = 1024;

impl Neighbours {
    /// Each list in increasing index order.
    pub fn new(points: &[Point], radius: f32) -> Self {
        let grid = RadiusGrid::new(points, radius);
        let pieces: Vec<FlatLists<u32>> = points
            .par_chunks(NEIGHBOURS_CHUNK)
            .map(|chunk| {
                let mut lists = FlatLists::with_capacity(chunk.len());
                for p in chunk {
                    lists
                        .push_with(|out| grid.for_each_within(p, |j| out.push(j)))
                        .sort_unstable();
                }
                lists
            })
            .collect();
        let mut lists = FlatLists::with_capacity(points.len());
        for piece in pieces {
            lists.append(piece);
        }
        Self { radius, lists }
    }

    /// The neighbours of point `i` within `r` (at most `self.radius`).
    pub fn of<'a>(
        &'a self,
        points: &'a [Point],
        i: usize,
        r: f32,
    ) -> impl Iterator<Item = u32> + 'a {
        let p = points[i];
        let all = r >= self.radius;
        self.lists
            .get(i)
            .iter()
            .copied()
            .filter(move |&j| all || points[j as usize].distance(&p) <= r)
    }
}

/// Union–find with the smaller index as root, so that components are named by their first
/// member whatever the order of unions.
#[derive(Clone)]
pub(crate) struct Dsu(Vec<u32>);

impl Dsu {
    pub(crate) fn new(n: usize) -> Self {
        Self((0..n as u32).collect())
    }

    pub(crate) fn root(&mut self, mut i: u32) -> u32 {
        while self.0[i as usize] != i {
            self.0[i as usize] = self.0[self.0[i as usize] as usize];
            i = self.0[i as usize];
        }
        i
    }

    pub(crate) fn union(&mut self, a: u32, b: u32) {
        let (a, b) = (self.root(a), self.root(b));
        if a != b {
            let (lo, hi) = (a.min(b), a.max(b));
            self.0[hi as usize] = lo;
        }
    }

    /// The components, each sorted, ordered by their first member (which is their root).
    pub(crate) fn groups(&mut self) -> Vec<Vec<u32>> {
        let mut members: Vec<Vec<u32>> = vec![Vec::new(); self.0.len()];
        for i in 0..self.0.len() as u32 {
            let r = self.root(i);
            members[r as usize].push(i);
        }
        members.retain(|m| !m.is_empty());
        members
    }
}

/// Components of at least `min_size` members, each a sorted list of indices into `points`.
/// Components are ordered by their smallest member, so the result does not depend on threads.
pub fn euclidean_clusters(points: &[Point], tolerance: f32, min_size: usize) -> Vec<Vec<u32>> {
    clusters_of(
        points,
        &Neighbours::new(points, tolerance),
        tolerance,
        min_size,
    )
}

/// [`euclidean_clusters`] over neighbours found already (`tolerance` ≤ their radius).
pub fn clusters_of(
    points: &[Point],
    neighbours: &Neighbours,
    tolerance: f32,
    min_size: usize,
) -> Vec<Vec<u32>> {
    let mut dsu = Dsu::new(points.len());
    for i in 0..points.len() {
        for j in neighbours.of(points, i, tolerance) {
            dsu.union(i as u32, j);
        }
    }
    let mut groups = dsu.groups();
    groups.retain(|m| m.len() >= min_size.max(1));
    groups
}

/// Components of a cluster (sorted indices into `points`) linked within `tolerance`, as
/// positions into `members`, sorted, ordered by their first. `position[v]` is v's position in
/// its own cluster (`u32::MAX` for none): every point of a cluster is in `members`.
pub(crate) fn pieces_of(
    points: &[Point],
    neighbours: &Neighbours,
    members: &[u32],
    position: &[u32],
    tolerance: f32,
) -> Vec<Vec<u32>> {
    let mut dsu = Dsu::new(members.len());
    for (a, &i) in members.iter().enumerate() {
        for j in neighbours.of(points, i as usize, tolerance) {
            let b = position[j as usize];
            // A neighbour within the clustering's tolerance is in the same cluster.
            if (b as usize) < members.len() && members[b as usize] == j {
                dsu.union(a as u32, b);
            }
        }
    }
    dsu.groups()
}

/// Each point's position in its cluster, `u32::MAX` for a point in none.
pub(crate) fn positions(n: usize, clusters: &[Vec<u32>]) -> Vec<u32> {
    let mut position = vec![u32::MAX; n];
    for c in clusters {
        for (k, &v) in c.iter().enumerate() {
            position[v as usize] = k as u32;
        }
    }
    position
}

/// Parts each cluster where it holds two or more large pieces that a tighter tolerance keeps
/// apart: objects standing a centimetre apart are one cluster at the usual 2 cm, two at 1.5.
/// Pieces smaller than `min_part` (a handle seen past its body, an edge's noise) join the large
/// piece nearest them, as the wide tolerance joined them; a cluster with at most one large
/// piece stays whole. A piece is no object of its own, however many voxels it has, when it is
/// thin both across its footprint and in height (a saucepan's long handle) or does not come
/// down to the table (a handle again, or a pot's far inside seen over its near rim, which only
/// the rim's sides link to the near wall). Parts are sorted, in the clusters' order, and each
/// large piece's smallest member names it, so the result does not depend on threads.
pub fn split_at_gaps(
    points: &[Point],
    neighbours: &Neighbours,
    clusters: Vec<Vec<u32>>,
    rule: &GapRule,
    height: impl Fn(&Point) -> f32 + Sync,
) -> Vec<Vec<u32>> {
    let position = positions(points.len(), &clusters);
    clusters
        .into_par_iter()
        .map(|c| split_one(points, neighbours, &position, c, rule, &height))
        .collect::<Vec<_>>()
        .into_iter()
        .flatten()
        .collect()
}

/// When a piece of a cluster stands as an object of its own ([`split_at_gaps`]).
#[derive(Clone, Copy, Debug)]
pub struct GapRule {
    /// The tighter linking distance (m).
    pub tolerance: f32,
    /// Least voxels of a piece.
    pub min_voxels: usize,
    /// Least thickness across its footprint or in height (m).
    pub min_thickness: f32,
    /// Its lowest point at most this high above the table (m): it stands on the table.
    pub max_lift: f32,
}

impl GapRule {
    /// Whether `members` of `points` make an object of their own: large and thick enough
    /// ([`Self::large_and_thick`]) and standing on the table (`height` above it).
    pub fn stands_alone(
        &self,
        points: &[Point],
        members: &[u32],
        height: impl Fn(&Point) -> f32,
    ) -> bool {
        let lift = members
            .iter()
            .map(|&i| height(&points[i as usize]))
            .fold(f32::INFINITY, f32::min);
        self.large_and_thick(points, members) && lift <= self.max_lift
    }

    /// At least `min_voxels` of them, and `min_thickness` thick across their footprint or in
    /// height: more than a handle or a strip of rim.
    pub fn large_and_thick(&self, points: &[Point], members: &[u32]) -> bool {
        members.len() >= self.min_voxels && thickness(points, members) >= self.min_thickness
    }
}

/// How thick some points are: the narrow side of their footprint's smallest rectangle, or their
/// height, whichever is more. A box's face is tall, a plate wide; a handle is neither.
pub(crate) fn thickness(points: &[Point], members: &[u32]) -> f32 {
    let xy: Vec<[f32; 2]> = members
        .iter()
        .map(|&i| [points[i as usize].x, points[i as usize].y])
        .collect();
    let narrow = min_area_rect(&xy).map_or(0.0, |r| 2.0 * r.half_extents[0].min(r.half_extents[1]));
    let (lo, hi) = members
        .iter()
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), &i| {
            (lo.min(points[i as usize].z), hi.max(points[i as usize].z))
        });
    narrow.max(hi - lo)
}

fn split_one(
    points: &[Point],
    neighbours: &Neighbours,
    position: &[u32],
    cluster: Vec<u32>,
    rule: &GapRule,
    height: &(impl Fn(&Point) -> f32 + Sync),
) -> Vec<Vec<u32>> {
    if cluster.len() < 2 * rule.min_voxels.max(1) {
        return vec![cluster];
    }
    let pts: Vec<Point> = cluster.iter().map(|&v| points[v as usize]).collect();
    let pieces = pieces_of(points, neighbours, &cluster, position, rule.tolerance);
    let (large, small): (Vec<Vec<u32>>, Vec<Vec<u32>>) = pieces
        .into_iter()
        .partition(|piece| rule.stands_alone(&pts, piece, height));
    if large.len() < 2 {
        return vec![cluster];
    }
    // Each small piece joins the large piece with the point nearest any of its points.
    let mut owner = vec![u32::MAX; pts.len()];
    let mut large_pts = Vec::new();
    let mut large_of = Vec::new();
    for (k, piece) in large.iter().enumerate() {
        for &i in piece {
            owner[i as usize] = k as u32;
            large_pts.push(pts[i as usize]);
            large_of.push(k as u32);
        }
    }
    let tree = KdTree::new(&large_pts);
    for piece in &small {
        let nearest = piece
            .iter()
            .filter_map(|&i| tree.nearest(&pts[i as usize]))
            .min_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
        if let Some((j, _)) = nearest {
            for &i in piece {
                owner[i as usize] = large_of[j];
            }
        }
    }
    let mut parts: Vec<Vec<u32>> = vec![Vec::new(); large.len()];
    for (i, &o) in owner.iter().enumerate() {
        if o != u32::MAX {
            parts[o as usize].push(cluster[i]);
        }
    }
    for p in &mut parts {
        p.sort_unstable();
    }
    parts.sort_by_key(|p| p[0]);
    parts
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_blobs_and_noise() {
        let mut pts = Vec::new();
        for i in 0..30 {
            pts.push(Point::new(i as f32 * 0.005, 0.0, 0.0));
            pts.push(Point::new(1.0 + i as f32 * 0.005, 0.0, 0.0));
        }
        pts.push(Point::new(0.5, 0.5, 0.5));
        let c = euclidean_clusters(&pts, 0.01, 5);
        assert_eq!(c.len(), 2);
        assert!(c.iter().all(|m| m.len() == 30));
        assert_eq!(c[0][0], 0);
        assert!(c[0].iter().all(|&i| pts[i as usize].x < 0.5));
    }

    #[test]
    fn two_objects_under_two_centimetres_apart_part_and_a_handle_stays() {
        // Two 10 × 10 cm plates of 1 cm voxels, 1.7 cm apart; a 3-voxel "handle" 1.8 cm off
        // the first.
        let mut pts = Vec::new();
        for i in 0..10 {
            for j in 0..10 {
                pts.push(Point::new(i as f32 * 0.01, j as f32 * 0.01, 0.0));
                pts.push(Point::new(0.107 + i as f32 * 0.01, j as f32 * 0.01, 0.0));
            }
        }
        for k in 0..3 {
            pts.push(Point::new(-0.018, 0.03 + k as f32 * 0.01, 0.0));
        }
        let coarse = euclidean_clusters(&pts, 0.02, 5);
        assert_eq!(coarse.len(), 1);
        let rule = GapRule {
            tolerance: 0.015,
            min_voxels: 40,
            min_thickness: 0.04,
            max_lift: 0.02,
        };
        let near = Neighbours::new(&pts, 0.02);
        let parts = split_at_gaps(&pts, &near, coarse, &rule, |p| p.z);
        assert_eq!(parts.len(), 2, "{parts:?}");
        let first = parts.iter().find(|p| p.contains(&0)).unwrap();
        assert_eq!(first.len(), 103, "the handle stays with the first plate");
        // One plate with its handle is not split.
        let one: Vec<Point> = pts.iter().filter(|p| p.x < 0.1).copied().collect();
        let coarse = euclidean_clusters(&one, 0.02, 5);
        let near_one = Neighbours::new(&one, 0.02);
        assert_eq!(
            split_at_gaps(&one, &near_one, coarse, &rule, |p| p.z).len(),
            1
        );
        // Lifted off the table, the second plate is no object of its own.
        let lifted = split_at_gaps(&pts, &near, euclidean_clusters(&pts, 0.02, 5), &rule, |p| {
            if p.x > 0.1 {
                0.05
            } else {
                0.0
            }
        });
        assert_eq!(lifted.len(), 1);
    }
}
