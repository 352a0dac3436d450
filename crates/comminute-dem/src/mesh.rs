//! Triangle-mesh walls from STL files (MODELS.md M-38: "arbitrary shells come as triangle
//! meshes"), fixed, translating, or rotating with the drum like the analytic walls of
//! [`crate::walls`].
//!
//! # Mesh, units and frames
//!
//! A [`TriMesh`] is parsed from the bytes of an ASCII or binary STL file by [`parse_stl`] (reading
//! the file is the caller's business; it is read fully or refused) and multiplied by a scale factor: `1.0` for an STL in metres
//! (the LIGGGHTS reference drums in `shared/benchmarks/liggghts/meshes` are in metres: their
//! `in.common` reads them with `fix mesh/surface` without a `scale`), `1e-3` for one in mm.
//! Vertices are identified by their exact coordinates (numbered as `stl_io` indexes them), triangles of
//! zero area are dropped. Triangles are two-sided: a sphere is pushed away from the side its
//! centre is on, whatever the winding (as in LIGGGHTS).
//!
//! The mesh lives in its own frame. A [`MeshWall`] places it in the lab:
//! * [`MeshMotion::Rotating`]: the mesh frame is the drum frame of [`crate::walls`], turned by the
//!   angle `theta` of [`crate::world::DrumState`] about +y through the origin and turning at its
//!   `omega`; at `theta = 0` the mesh frame is the lab frame (the frame `make_drum_stl.py` writes
//!   its drums in). A particle is queried by rotating its centre into the mesh frame
//!   ([`DrumPose::to_drum`]), and the contacts are rotated back; the wall moves at
//!   `(0, omega, 0) x contact_point`. The world has one drum angle: rotating meshes turn with
//!   [`crate::world::World::drum`](crate::world::WorldState::drum) (at rest at `theta = 0` when there is none). A drum whose
//!   analytic walls are switched off ([`crate::walls::Drum::without_walls`]) carries an STL drum
//!   alone.
//! * [`MeshMotion::Translating`]: at world time `t` the mesh is displaced by
//!   `offset + velocity t` (a fixed mesh has both zero); the wall moves at `velocity`.
//!
//! # Contact rule
//!
//! For a sphere of centre `p` and radius `r`, every triangle closer than `r` gives a candidate:
//! its closest point `q` to `p` (on the face, an edge or a vertex), the distance `d = |p - q|`,
//! overlap `r - d` and normal `(p - q) / d` (the face normal, towards `p`, for a face point). On a
//! mesh several candidates can be the same physical contact, so the candidates are reduced in
//! three steps:
//!
//! 1. **Local minima only.** A candidate on an edge or vertex whose point `q` also lies on another
//!    candidate triangle, which has a strictly closer point, is dropped: `q` is then not a local
//!    minimum of the distance over the surface, only the boundary of a triangle that the
//!    neighbour's contact already covers. This removes the spurious edge/vertex contacts next to
//!    a face contact on flat and convex regions.
//! 2. **Coincident points.** Candidates whose points coincide (within `1e-9` of the mesh's
//!    diagonal) are one contact: the shared edge or vertex of a convex edge or corner, or the seam
//!    between coplanar triangles, is counted once (by a face point if one of them is, else by the
//!    triangle of lowest index).
//! 3. **Smooth patches.** Triangles joined by an edge whose normals differ by less than the
//!    curvature angle ([`DEFAULT_CURVATURE_DEG`] = 5 degrees, LIGGGHTS' `curvature` in the
//!    reference's `in.common`) form one patch: a flat or gently curved wall, like the facets of a
//!    polygonal shell. Of the contacts on one patch whose normals are within the curvature angle
//!    of each other, only the deepest is kept: a ball in the concave seam between two facets of
//!    the shell touches both facets, but feels the shell once, as it does the analytic cylinder
//!    (the overlap is continuous across the seam; the normal turns by the seam's angle when the
//!    deepest contact passes to the next facet). LIGGGHTS does much the same: its
//!    `FixContactHistoryMesh::coplanarContactAlready` skips a triangle whose coplanar neighbour
//!    (normals within the curvature angle) was already handled in the step, the first one rather
//!    than the deepest.
//!
//! So a sphere resting on a plane made of many triangles has exactly one contact, with the
//! distance and normal of the plane, wherever it sits (face, edge or vertex), and one rolling
//! across the edge between coplanar triangles feels no bump. A sphere in a corner between two
//! patches (lifter side and shell, shell and end plate) gets one contact from each, as from the
//! analytic walls. Beyond the curvature angle a concave edge is a genuine corner, a convex one a
//! rounded edge (the normal along the edge-to-centre line).
//!
//! # Wall ids and the tangential history
//!
//! A contact's wall id keys its tangential history in [`crate::world::World`]. The mesh's ids
//! occupy a block of [`TriMesh::id_span`] ids from the base the world gives it
//! ([`MESH_WALL_ID_BASE`] = 3000 for the first mesh, the next mesh's block follows, see
//! [`mesh_wall_ids`]): the deepest contact with a patch has the id `base + patch`, so the history
//! is kept while a ball rolls or slides from triangle to triangle of a flat or gently curved wall
//! (the whole shell of the reference drum is one patch, like the analytic shell's one id).
//! LIGGGHTS (`src/fix_contact_history_mesh_I.h` of LIGGGHTS-PUBLIC 3.x) does the same for
//! coplanar neighbours, i.e. triangles sharing a node whose normals are within its curvature
//! angle: `checkCoplanarContactHistory` copies the history of a coplanar neighbour into a new
//! triangle contact, so its history is not lost from triangle to triangle of a flat wall either.
//! Limits: the history is lost, and the collision event
//! split in two, when a contact moves across a sharp edge from one patch to another (e.g. over the
//! corner from a lifter's top face to its side, where the analytic lifter keeps one id for the
//! whole bar): LIGGGHTS, which only copies between coplanar neighbours, loses it there too. A
//! second contact with the same patch (only possible where a patch curves more tightly than the
//! ball, e.g. a finely tessellated fillet smaller than the ball) gets the id
//! `base + patches + triangle`, so it too loses its history when it moves to the next triangle.
//!
//! # In the world
//!
//! [`crate::world::World::meshes`](crate::world::WorldState::meshes) holds the mesh walls; their contacts join the drum's and the
//! planes' in the force loop and in every wall query (energy accounting, breakage), with the
//! wall's velocity at the contact point. The contacts of a rotating mesh are drum contacts: their
//! torque about the axis (and the rolling reaction, for LIGGGHTS' rolling model) adds to the drum
//! torque, hence to the mill power, exactly as the analytic drum's, and they count in the shell
//! histogram (toe and shoulder) unless their normal is within 60 degrees of the axis (end plates).
//! A ball-wall collision event names the wall id in `j` ([`mesh_wall_ids`] tells which mesh).
//!
//! # Speed
//!
//! A uniform grid over the triangles' bounding boxes in the mesh frame is built once; a rotating
//! mesh is never rebuilt, the particles are brought into its frame. Each cell lists the triangles
//! within a reach of it, so a sphere no larger than the reach is looked up in the one cell of its
//! centre (a larger one visits the cells around, each triangle tested once, in the first visited
//! cell that lists it, without a visited list). Defaults: cells of `(V_box / triangles)^(1/3)`,
//! reach half a cell; [`TriMesh::with_grid`] sets both (for a mill, the reach is the ball
//! radius).

use std::io::{Read, Seek};
use std::ops::Range;

use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::error::{DemError, Result};
use crate::walls::{DrumPose, WallContact, WallContacts};

/// Wall id of the first id block of the meshes of a [`crate::world::World`] (drum walls are
/// below 1000, planes `1000 + k`).
pub const MESH_WALL_ID_BASE: u32 = 3000;

/// Default curvature angle (degrees): neighbouring triangles whose normals differ by less are one
/// smooth patch (LIGGGHTS' `curvature 5` of the reference runs).
pub const DEFAULT_CURVATURE_DEG: f64 = 5.0;

/// Most candidate triangles examined per query (the deepest are kept beyond).
const MAX_HITS: usize = 16;

/// Most grid cells (the cell size grows to stay below).
const MAX_CELLS: usize = 1 << 22;

/// Most grid entries (triangle references) of a mesh.
const MAX_ENTRIES: usize = 1 << 26;

/// No neighbour across an edge (a free or non-manifold edge).
const NO_NEIGHBOUR: u32 = u32::MAX;

/// Where on its triangle a contact point lies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Feature {
    /// Inside the face.
    Face,
    /// On edge `k` (0: vertices 0-1, 1: vertices 1-2, 2: vertices 2-0).
    Edge(u8),
    /// On vertex `k`.
    Vertex(u8),
}

/// One contact of a sphere with a mesh, in the mesh frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeshContact {
    /// Index of the triangle (in [`TriMesh::triangles`]).
    pub triangle: u32,
    /// Id within the mesh's id block: the patch (`< patches`) or `patches + triangle` (see the
    /// module docs).
    pub local_id: u32,
    /// Overlap (m), > 0.
    pub overlap_m: f64,
    /// Unit normal from the wall into the particle.
    pub normal: DVec3,
    /// Contact point on the triangle (m); the centre is `point + (radius - overlap_m) normal`.
    pub point: DVec3,
    /// Where the point lies on its triangle.
    pub feature: Feature,
}

/// Precomputed geometry of one triangle.
#[derive(Debug, Clone, Copy)]
struct TriGeom {
    a: DVec3,
    b: DVec3,
    c: DVec3,
    ab: DVec3,
    ac: DVec3,
    /// Unit normal by the winding (right hand).
    normal: DVec3,
}

/// What a query checks first: the triangle's bounding box (padded by the length tolerance) and
/// the first cell its grid entries start from.
#[derive(Debug, Clone, Copy)]
struct TriBox {
    lo: DVec3,
    hi: DVec3,
    cell_lo: [u32; 3],
}

impl TriBox {
    /// Whether the box meets the axis-aligned box from `lo` to `hi`.
    #[inline]
    fn meets(&self, lo: DVec3, hi: DVec3) -> bool {
        !(hi.x < self.lo.x
            || hi.y < self.lo.y
            || hi.z < self.lo.z
            || lo.x > self.hi.x
            || lo.y > self.hi.y
            || lo.z > self.hi.z)
    }
}

impl TriGeom {
    /// Closest point of the triangle to `p`, and the feature it lies on (Ericson's Voronoi-region
    /// walk, Real-Time Collision Detection 5.1.5).
    #[inline]
    fn closest_point(&self, p: DVec3) -> (DVec3, Feature) {
        let (ab, ac) = (self.ab, self.ac);
        let ap = p - self.a;
        let d1 = ab.dot(ap);
        let d2 = ac.dot(ap);
        if d1 <= 0.0 && d2 <= 0.0 {
            return (self.a, Feature::Vertex(0));
        }
        let bp = p - self.b;
        let d3 = ab.dot(bp);
        let d4 = ac.dot(bp);
        if d3 >= 0.0 && d4 <= d3 {
            return (self.b, Feature::Vertex(1));
        }
        let vc = d1 * d4 - d3 * d2;
        if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
            return (self.a + ab * (d1 / (d1 - d3)), Feature::Edge(0));
        }
        let cp = p - self.c;
        let d5 = ab.dot(cp);
        let d6 = ac.dot(cp);
        if d6 >= 0.0 && d5 <= d6 {
            return (self.c, Feature::Vertex(2));
        }
        let vb = d5 * d2 - d1 * d6;
        if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
            return (self.a + ac * (d2 / (d2 - d6)), Feature::Edge(2));
        }
        let va = d3 * d6 - d5 * d4;
        if va <= 0.0 && d4 >= d3 && d5 >= d6 {
            let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
            return (self.b + (self.c - self.b) * w, Feature::Edge(1));
        }
        let denom = 1.0 / (va + vb + vc);
        (self.a + ab * (vb * denom) + ac * (vc * denom), Feature::Face)
    }
}

/// The uniform grid over the triangles (compressed rows: the triangles of cell `k` are
/// `items[start[k]..start[k + 1]]`). Cell `k` lists every triangle whose bounding box meets the
/// cell grown by `reach` on every side, so that a sphere of radius up to `reach` finds all its
/// triangles in the cell of its centre.
#[derive(Debug, Clone)]
struct Grid {
    origin: DVec3,
    cell: f64,
    reach: f64,
    inv_cell: f64,
    dims: [u32; 3],
    start: Vec<u32>,
    items: Vec<u32>,
}

impl Grid {
    #[inline]
    fn index(&self, x: u32, y: u32, z: u32) -> usize {
        (z as usize * self.dims[1] as usize + y as usize) * self.dims[0] as usize + x as usize
    }

    /// Cell coordinates of `x` along each axis, clamped into the grid.
    #[inline]
    fn cell_of(&self, x: DVec3) -> [u32; 3] {
        let f = (x - self.origin) * self.inv_cell;
        // Truncation is the floor of a non-negative number (and `as` saturates; NaN gives 0).
        let c = |v: f64, n: u32| (v.max(0.0) as u32).min(n - 1);
        [c(f.x, self.dims[0]), c(f.y, self.dims[1]), c(f.z, self.dims[2])]
    }

    #[inline]
    fn upper(&self) -> DVec3 {
        self.origin + DVec3::new(self.dims[0] as f64, self.dims[1] as f64, self.dims[2] as f64) * self.cell
    }
}

/// A triangle mesh with its precomputed face data, patches and search grid (see the module docs).
/// It serialises as its vertices, triangles, curvature angle and cell size, and is rebuilt
/// (identically) when read back.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(into = "TriMeshData", try_from = "TriMeshData")]
pub struct TriMesh {
    vertices: Vec<DVec3>,
    triangles: Vec<[u32; 3]>,
    geom: Vec<TriGeom>,
    boxes: Vec<TriBox>,
    /// Neighbour across each edge, [`NO_NEIGHBOUR`] for a free or non-manifold edge.
    neighbours: Vec<[u32; 3]>,
    patch: Vec<u32>,
    n_patches: u32,
    curvature_deg: f64,
    cos_curvature: f64,
    grid: Grid,
    /// Length tolerance (m): `1e-9` of the bounding-box diagonal.
    eps: f64,
    dropped_degenerate: usize,
}

/// What a [`TriMesh`] serialises as.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct TriMeshData {
    vertices: Vec<DVec3>,
    triangles: Vec<[u32; 3]>,
    curvature_deg: f64,
    cell_m: f64,
    #[serde(default)]
    reach_m: f64,
}

impl From<TriMesh> for TriMeshData {
    fn from(m: TriMesh) -> Self {
        Self {
            cell_m: m.grid.cell,
            reach_m: m.grid.reach,
            vertices: m.vertices,
            triangles: m.triangles,
            curvature_deg: m.curvature_deg,
        }
    }
}

/// Two meshes are equal when they have the same vertices, triangles and curvature angle: the
/// geometry and the contact rule (the search grid, which changes no result, is not compared).
impl PartialEq for TriMesh {
    fn eq(&self, other: &Self) -> bool {
        self.vertices == other.vertices
            && self.triangles == other.triangles
            && self.curvature_deg.to_bits() == other.curvature_deg.to_bits()
    }
}

impl TryFrom<TriMeshData> for TriMesh {
    type Error = DemError;
    fn try_from(d: TriMeshData) -> Result<Self> {
        TriMesh::build(d.vertices, d.triangles, d.curvature_deg, Some((d.cell_m, d.reach_m)))
    }
}

fn mesh_error(message: String) -> DemError {
    DemError::Mesh(message)
}

impl TriMesh {
    /// Parses an ASCII or binary STL ([`parse_stl`]: read fully, or refused) and multiplies the
    /// coordinates by `scale` (1 for metres, 1e-3 for mm).
    pub fn from_stl<R: Read + Seek>(reader: &mut R, scale: f64) -> Result<Self> {
        let mut bytes = Vec::new();
        reader.read_to_end(&mut bytes).map_err(|e| mesh_error(format!("reading the STL: {e}")))?;
        Self::from_stl_bytes(&bytes, scale)
    }

    /// [`TriMesh::from_stl`] from the bytes of an STL file.
    pub fn from_stl_bytes(bytes: &[u8], scale: f64) -> Result<Self> {
        if !(scale.is_finite() && scale > 0.0) {
            return Err(mesh_error(format!("the STL scale must be positive, got {scale}")));
        }
        let faces = parse_stl(bytes)?;
        // Vertices by their exact f32 coordinates, numbered in the order they first appear (as
        // `stl_io` indexes them).
        let mut index = std::collections::HashMap::new();
        let mut vertices = Vec::new();
        let mut triangles = Vec::with_capacity(faces.len());
        for f in &faces {
            triangles.push(f.map(|v| {
                *index.entry(v.map(f32::to_bits)).or_insert_with(|| {
                    vertices.push(DVec3::new(f64::from(v[0]), f64::from(v[1]), f64::from(v[2])) * scale);
                    (vertices.len() - 1) as u32
                })
            }));
        }
        Self::new(vertices, triangles)
    }

    /// A mesh from vertices (m) and triangles (vertex indices), with the default curvature angle
    /// and grid. Triangles of zero area are dropped ([`TriMesh::dropped_degenerate`]).
    pub fn new(vertices: Vec<DVec3>, triangles: Vec<[u32; 3]>) -> Result<Self> {
        Self::build(vertices, triangles, DEFAULT_CURVATURE_DEG, None)
    }

    /// A mesh from separate triangles (m), vertices with exactly equal coordinates merged (as an
    /// STL is read).
    pub fn from_triangles(triangles: &[[DVec3; 3]]) -> Result<Self> {
        let mut index = std::collections::HashMap::new();
        let mut vertices = Vec::new();
        let mut tris = Vec::with_capacity(triangles.len());
        for t in triangles {
            tris.push(t.map(|v| {
                *index.entry([v.x.to_bits(), v.y.to_bits(), v.z.to_bits()]).or_insert_with(|| {
                    vertices.push(v);
                    (vertices.len() - 1) as u32
                })
            }));
        }
        Self::new(vertices, tris)
    }

    /// A closed drum of `facets` flat facets around the axis +y (their corners at `radius_m`
    /// from it, `facets >= 3`) spanning `0 <= y <= length_m`, with both end plates: a smooth
    /// STL-like drum for [`crate::mill::MillSpec::drum_mesh`] (its facets' middles lie at
    /// `radius_m cos(pi / facets)` from the axis).
    pub fn closed_cylinder(radius_m: f64, length_m: f64, facets: usize) -> Result<Self> {
        comminute_core::error::positive("cylinder radius_m", radius_m)?;
        comminute_core::error::positive("cylinder length_m", length_m)?;
        if facets < 3 {
            return Err(mesh_error(format!("a cylinder needs at least 3 facets, not {facets}")));
        }
        // (The last facet closes on the first one's vertices: one shared seam.)
        let at = |k: usize, y: f64| {
            let a = std::f64::consts::TAU * (k % facets) as f64 / facets as f64;
            DVec3::new(radius_m * a.cos(), y, radius_m * a.sin())
        };
        let (c0, c1) = (DVec3::ZERO, DVec3::new(0.0, length_m, 0.0));
        let mut tris = Vec::with_capacity(4 * facets);
        for k in 0..facets {
            let (a0, a1, b0, b1) = (at(k, 0.0), at(k, length_m), at(k + 1, 0.0), at(k + 1, length_m));
            tris.extend([[a0, b0, b1], [a0, b1, a1], [c0, b0, a0], [c1, a1, b1]]);
        }
        Self::from_triangles(&tris)
    }

    /// The same mesh with another curvature angle (degrees, in [0, 90)) for its patches.
    pub fn with_curvature_deg(self, curvature_deg: f64) -> Result<Self> {
        let grid = (self.grid.cell, self.grid.reach);
        Self::build(self.vertices, self.triangles, curvature_deg, Some(grid))
    }

    /// The same mesh with another search grid: cells of `cell_m` (m), each listing the triangles
    /// within `reach_m` (m) of it. A sphere of radius up to `reach_m` is looked up in the one cell
    /// of its centre (set it to the largest particle radius); a larger one visits the cells around
    /// (correct, slower). Smaller cells give fewer candidates per query and longer lists in all;
    /// the cell grows when the grid would exceed about four million cells. Results do not depend
    /// on the grid.
    pub fn with_grid(self, cell_m: f64, reach_m: f64) -> Result<Self> {
        Self::build(self.vertices, self.triangles, self.curvature_deg, Some((cell_m, reach_m)))
    }

    fn build(
        vertices: Vec<DVec3>,
        triangles: Vec<[u32; 3]>,
        curvature_deg: f64,
        grid: Option<(f64, f64)>,
    ) -> Result<Self> {
        if let Some((cell, reach)) = grid
            && !(cell.is_finite() && cell > 0.0 && reach.is_finite() && reach >= 0.0)
        {
            return Err(mesh_error(format!(
                "the grid needs a positive cell and a non-negative reach, got {cell} m and {reach} m"
            )));
        }
        if !(curvature_deg.is_finite() && (0.0..90.0).contains(&curvature_deg)) {
            return Err(mesh_error(format!("the curvature angle must be in [0, 90) degrees, got {curvature_deg}")));
        }
        if let Some(v) = vertices.iter().find(|v| !v.is_finite()) {
            return Err(mesh_error(format!("a vertex is not finite: {v}")));
        }
        if triangles.iter().flatten().any(|&i| i as usize >= vertices.len()) {
            return Err(mesh_error("a triangle refers to a missing vertex".to_string()));
        }
        let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
        for t in &triangles {
            for &i in t {
                lo = lo.min(vertices[i as usize]);
                hi = hi.max(vertices[i as usize]);
            }
        }
        let diag = (hi - lo).length();
        if triangles.is_empty() || diag.is_nan() || diag <= 0.0 {
            return Err(mesh_error("the mesh has no triangle of non-zero size".to_string()));
        }
        let eps = 1e-9 * diag;
        // Drop zero-area triangles (relative to the mesh size).
        let n_in = triangles.len();
        let triangles: Vec<[u32; 3]> = triangles
            .into_iter()
            .filter(|t| {
                let [a, b, c] = t.map(|i| vertices[i as usize]);
                (b - a).cross(c - a).length() > 1e-12 * diag * diag
            })
            .collect();
        let dropped_degenerate = n_in - triangles.len();
        if triangles.is_empty() {
            return Err(mesh_error("every triangle of the mesh has zero area".to_string()));
        }
        let geom: Vec<TriGeom> = triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| vertices[i as usize]);
                let (ab, ac) = (b - a, c - a);
                TriGeom { a, b, c, ab, ac, normal: ab.cross(ac).normalize() }
            })
            .collect();

        // Edge neighbours and patches (union-find over edges within the curvature angle).
        let cos_curvature = curvature_deg.to_radians().cos();
        let mut edges: Vec<((u32, u32), u32, u8)> = Vec::with_capacity(3 * triangles.len());
        for (k, t) in triangles.iter().enumerate() {
            for e in 0..3 {
                let (i, j) = (t[e], t[(e + 1) % 3]);
                edges.push(((i.min(j), i.max(j)), k as u32, e as u8));
            }
        }
        edges.sort_unstable();
        let mut neighbours = vec![[NO_NEIGHBOUR; 3]; triangles.len()];
        let mut parent: Vec<u32> = (0..triangles.len() as u32).collect();
        fn root(parent: &mut [u32], mut i: u32) -> u32 {
            while parent[i as usize] != i {
                parent[i as usize] = parent[parent[i as usize] as usize];
                i = parent[i as usize];
            }
            i
        }
        let mut s = 0;
        while s < edges.len() {
            let mut e = s + 1;
            while e < edges.len() && edges[e].0 == edges[s].0 {
                e += 1;
            }
            let run = &edges[s..e];
            if run.len() == 2 {
                let ((_, ta, ea), (_, tb, eb)) = ((run[0].0, run[0].1, run[0].2), (run[1].0, run[1].1, run[1].2));
                neighbours[ta as usize][ea as usize] = tb;
                neighbours[tb as usize][eb as usize] = ta;
            }
            for x in 0..run.len() {
                for y in x + 1..run.len() {
                    let (ta, tb) = (run[x].1, run[y].1);
                    if geom[ta as usize].normal.dot(geom[tb as usize].normal).abs() >= cos_curvature {
                        let (ra, rb) = (root(&mut parent, ta), root(&mut parent, tb));
                        if ra != rb {
                            parent[ra.max(rb) as usize] = ra.min(rb);
                        }
                    }
                }
            }
            s = e;
        }
        let mut patch = vec![u32::MAX; triangles.len()];
        let mut n_patches = 0u32;
        let mut root_patch = vec![u32::MAX; triangles.len()];
        for (k, pk) in patch.iter_mut().enumerate() {
            let r = root(&mut parent, k as u32) as usize;
            if root_patch[r] == u32::MAX {
                root_patch[r] = n_patches;
                n_patches += 1;
            }
            *pk = root_patch[r];
        }

        // The grid.
        let origin = lo - DVec3::splat(2.0 * eps);
        let extent = (hi - lo) + DVec3::splat(4.0 * eps);
        let (mut cell, reach) = grid.unwrap_or_else(|| {
            let e = extent.max(DVec3::splat(0.01 * diag));
            let cell = (e.x * e.y * e.z / triangles.len() as f64).cbrt();
            (cell, 0.5 * cell)
        });
        let dims_for = |cell: f64| {
            let d = |x: f64| ((x / cell).ceil() as u64).clamp(1, 1 << 20) as u32;
            [d(extent.x), d(extent.y), d(extent.z)]
        };
        let mut dims = dims_for(cell);
        while dims.iter().map(|&d| d as usize).product::<usize>() > MAX_CELLS {
            cell *= 1.25;
            dims = dims_for(cell);
        }
        let mut grid = Grid { origin, cell, reach, inv_cell: 1.0 / cell, dims, start: Vec::new(), items: Vec::new() };
        let n_cells = dims.iter().map(|&d| d as usize).product::<usize>();
        // Each triangle goes into the cells its box meets once grown by the reach.
        let mut boxes = Vec::with_capacity(geom.len());
        let mut ranges = Vec::with_capacity(geom.len());
        let mut entries = 0usize;
        for g in &geom {
            let (lo, hi) = (g.a.min(g.b).min(g.c) - DVec3::splat(eps), g.a.max(g.b).max(g.c) + DVec3::splat(eps));
            let (cl, ch) = (grid.cell_of(lo - DVec3::splat(reach)), grid.cell_of(hi + DVec3::splat(reach)));
            entries += (0..3).map(|k| (ch[k] - cl[k] + 1) as usize).product::<usize>();
            boxes.push(TriBox { lo, hi, cell_lo: cl });
            ranges.push((cl, ch));
        }
        if entries > MAX_ENTRIES {
            return Err(mesh_error(format!(
                "a grid of {cell} m cells reaching {reach} m needs {entries} entries: use larger cells or a shorter reach"
            )));
        }
        let mut count = vec![0u32; n_cells + 1];
        for (cl, ch) in &ranges {
            for z in cl[2]..=ch[2] {
                for y in cl[1]..=ch[1] {
                    for x in cl[0]..=ch[0] {
                        count[grid.index(x, y, z) + 1] += 1;
                    }
                }
            }
        }
        for k in 0..n_cells {
            count[k + 1] += count[k];
        }
        let mut fill = count.clone();
        let mut items = vec![0u32; count[n_cells] as usize];
        for (t, (cl, ch)) in ranges.iter().enumerate() {
            for z in cl[2]..=ch[2] {
                for y in cl[1]..=ch[1] {
                    for x in cl[0]..=ch[0] {
                        let k = grid.index(x, y, z);
                        items[fill[k] as usize] = t as u32;
                        fill[k] += 1;
                    }
                }
            }
        }
        grid.start = count;
        grid.items = items;
        Ok(Self {
            vertices,
            triangles,
            geom,
            boxes,
            neighbours,
            patch,
            n_patches,
            curvature_deg,
            cos_curvature,
            grid,
            eps,
            dropped_degenerate,
        })
    }

    /// The vertices (m, mesh frame).
    pub fn vertices(&self) -> &[DVec3] {
        &self.vertices
    }

    /// The triangles (vertex indices), zero-area ones dropped.
    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.triangles
    }

    /// Number of triangles.
    pub fn len(&self) -> usize {
        self.triangles.len()
    }

    /// Whether the mesh has no triangle (never true for a built mesh).
    pub fn is_empty(&self) -> bool {
        self.triangles.is_empty()
    }

    /// How many zero-area triangles were dropped when the mesh was built.
    pub fn dropped_degenerate(&self) -> usize {
        self.dropped_degenerate
    }

    /// Unit normal of triangle `t` by its winding (right hand).
    pub fn normal(&self, t: usize) -> DVec3 {
        self.geom[t].normal
    }

    /// The triangles across the three edges of triangle `t` (edge `k` from vertex `k` to vertex
    /// `k + 1`), `None` for a free edge or one shared by more than two triangles.
    pub fn neighbours(&self, t: usize) -> [Option<u32>; 3] {
        self.neighbours[t].map(|n| (n != NO_NEIGHBOUR).then_some(n))
    }

    /// The patch of triangle `t` (see the module docs).
    pub fn patch(&self, t: usize) -> u32 {
        self.patch[t]
    }

    /// Number of patches.
    pub fn patches(&self) -> u32 {
        self.n_patches
    }

    /// Number of wall ids the mesh needs: one per patch and one per triangle.
    pub fn id_span(&self) -> u32 {
        self.n_patches + self.triangles.len() as u32
    }

    /// Curvature angle of the patches (degrees).
    pub fn curvature_deg(&self) -> f64 {
        self.curvature_deg
    }

    /// Edge of the grid cells (m).
    pub fn cell_size(&self) -> f64 {
        self.grid.cell
    }

    /// Reach of the grid cells (m): the largest sphere radius looked up in one cell.
    pub fn reach(&self) -> f64 {
        self.grid.reach
    }

    /// Bounding box of the vertices (m, mesh frame): (lower corner, upper corner).
    pub fn bounds(&self) -> (DVec3, DVec3) {
        let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
        for t in &self.triangles {
            for &i in t {
                lo = lo.min(self.vertices[i as usize]);
                hi = hi.max(self.vertices[i as usize]);
            }
        }
        (lo, hi)
    }

    /// The contacts of a sphere of centre `p` (m, mesh frame) and radius `radius` with the mesh,
    /// after the reduction of the module docs, deepest first, handed to `emit` (mesh frame).
    pub fn query(&self, p: DVec3, radius: f64, emit: impl FnMut(&MeshContact)) {
        let (plo, phi) = (p - DVec3::splat(radius), p + DVec3::splat(radius));
        let (r2, mut hits) = (radius * radius, Hits::new());
        self.walk(p, radius, |t| {
            if let Some(hit) = self.hit(t, p, radius, r2, plo, phi) {
                hits.push(hit);
            }
        });
        self.emit_hits(&mut hits, radius, emit);
    }

    /// The triangles a sphere of centre `p` (m, mesh frame) and radius `reach` may touch, for
    /// [`TriMesh::query_among`]: those closer than `reach` (in the order of the grid walk),
    /// appended to `out` once each. A sphere of radius `r` whose centre is within `reach - r` of
    /// `p` touches none but these.
    pub(crate) fn candidates(&self, p: DVec3, reach: f64, out: &mut Vec<u32>) {
        let (plo, phi) = (p - DVec3::splat(reach), p + DVec3::splat(reach));
        self.walk(p, reach, |t| {
            if self.boxes[t as usize].meets(plo, phi) {
                let tg = &self.geom[t as usize];
                if (p - tg.a).dot(tg.normal).abs() < reach && tg.closest_point(p).0.distance_squared(p) < reach * reach
                {
                    out.push(t);
                }
            }
        });
    }

    /// Visits once each triangle the grid lists near a sphere of centre `p` and radius `reach`
    /// (every triangle within `reach` is among them): the cell of the centre when the radius is
    /// within the grid's reach, else the cells around, each triangle in the first visited cell
    /// that lists it. Nothing when the sphere's cube misses the grid.
    #[inline]
    fn walk(&self, p: DVec3, reach: f64, mut visit: impl FnMut(u32)) {
        let g = &self.grid;
        let (plo, phi) = (p - DVec3::splat(reach), p + DVec3::splat(reach));
        let up = g.upper();
        if phi.x < g.origin.x
            || phi.y < g.origin.y
            || phi.z < g.origin.z
            || plo.x > up.x
            || plo.y > up.y
            || plo.z > up.z
            || !p.is_finite()
        {
            return;
        }
        let grow = reach - g.reach;
        let (clo, chi) = if grow > 0.0 {
            (g.cell_of(p - DVec3::splat(grow)), g.cell_of(p + DVec3::splat(grow)))
        } else {
            let c = g.cell_of(p);
            (c, c)
        };
        let single = clo == chi;
        for z in clo[2]..=chi[2] {
            for y in clo[1]..=chi[1] {
                let row = g.index(0, y, z);
                for x in clo[0]..=chi[0] {
                    let k = row + x as usize;
                    for &t in &g.items[g.start[k] as usize..g.start[k + 1] as usize] {
                        let bx = &self.boxes[t as usize];
                        if single
                            || (x == clo[0].max(bx.cell_lo[0])
                                && y == clo[1].max(bx.cell_lo[1])
                                && z == clo[2].max(bx.cell_lo[2]))
                        {
                            visit(t);
                        }
                    }
                }
            }
        }
    }

    /// [`TriMesh::query`] over the triangles `among` only (from [`TriMesh::candidates`], which
    /// must hold every triangle the sphere touches): the same contacts, as the reduction does not
    /// depend on the order the triangles are visited in.
    pub(crate) fn query_among(&self, p: DVec3, radius: f64, among: &[u32], emit: impl FnMut(&MeshContact)) {
        if among.is_empty() {
            return;
        }
        let (plo, phi) = (p - DVec3::splat(radius), p + DVec3::splat(radius));
        let (r2, mut hits) = (radius * radius, Hits::new());
        for &t in among {
            if let Some(hit) = self.hit(t, p, radius, r2, plo, phi) {
                hits.push(hit);
            }
        }
        self.emit_hits(&mut hits, radius, emit);
    }

    /// The candidate of triangle `t` for a sphere of centre `p` and radius `radius` (`r2` its
    /// square, `plo`/`phi` the corners of its bounding cube), if it is closer than the radius.
    #[inline]
    fn hit(&self, t: u32, p: DVec3, radius: f64, r2: f64, plo: DVec3, phi: DVec3) -> Option<Hit> {
        if !self.boxes[t as usize].meets(plo, phi) {
            return None;
        }
        let tg = &self.geom[t as usize];
        let h = (p - tg.a).dot(tg.normal);
        if h.abs() >= radius {
            return None;
        }
        let (q, feature) = tg.closest_point(p);
        let (dist, normal, q) = if feature == Feature::Face {
            let side = if h < 0.0 { -tg.normal } else { tg.normal };
            (h.abs(), side, p - side * h.abs())
        } else {
            let d = p - q;
            let d2 = d.length_squared();
            if d2 >= r2 {
                return None;
            }
            let dist = d2.sqrt();
            let side = if h < 0.0 { -tg.normal } else { tg.normal };
            (dist, if dist > self.eps { d / dist } else { side }, q)
        };
        Some(Hit { tri: t, q, dist, normal, feature, keep: true })
    }

    /// The contacts of the candidates collected in `hits`, reduced (see the module docs).
    #[inline]
    fn emit_hits(&self, hits: &mut Hits, radius: f64, mut emit: impl FnMut(&MeshContact)) {
        match (hits.n, hits.more.as_mut()) {
            (0, _) => {}
            (1, _) => emit(&hits.first.contact(radius, self.patch[hits.first.tri as usize])),
            (n, Some(more)) => self.reduce(&mut more[..n], radius, emit),
            (_, None) => unreachable!("two or more candidates are in the array"),
        }
    }

    /// Steps 1-3 of the contact rule on two or more candidates.
    fn reduce(&self, hits: &mut [Hit], radius: f64, mut emit: impl FnMut(&MeshContact)) {
        let eps = self.eps;
        // Independent of the grid: face points first, then by triangle index.
        hits.sort_unstable_by_key(|h| (h.feature != Feature::Face, h.tri));
        // 1. Edge and vertex points that lie on another candidate with a closer point.
        for i in 0..hits.len() {
            if hits[i].feature == Feature::Face {
                continue;
            }
            let (qi, di) = (hits[i].q, hits[i].dist);
            let covered = hits.iter().enumerate().any(|(j, o)| {
                j != i && o.dist < di - eps && {
                    let (cp, _) = self.geom[o.tri as usize].closest_point(qi);
                    cp.distance_squared(qi) <= eps * eps
                }
            });
            if covered {
                hits[i].keep = false;
            }
        }
        // 2. Coincident points: keep the first (a face point if there is one).
        for i in 1..hits.len() {
            if hits[i].keep && hits[..i].iter().any(|o| o.keep && o.q.distance_squared(hits[i].q) <= eps * eps) {
                hits[i].keep = false;
            }
        }
        // 3. Deepest first; one contact per patch and direction.
        hits.sort_unstable_by(|a, b| a.dist.total_cmp(&b.dist).then(a.tri.cmp(&b.tri)));
        for i in 0..hits.len() {
            if !hits[i].keep {
                continue;
            }
            let (pi, ni) = (self.patch[hits[i].tri as usize], hits[i].normal);
            let mut first_of_patch = true;
            for o in hits[..i].iter().filter(|o| o.keep && self.patch[o.tri as usize] == pi) {
                first_of_patch = false;
                if o.normal.dot(ni) >= self.cos_curvature {
                    hits[i].keep = false;
                    break;
                }
            }
            if hits[i].keep {
                let h = &hits[i];
                let local = if first_of_patch { pi } else { self.n_patches + h.tri };
                emit(&h.contact(radius, local));
            }
        }
    }
}

/// One candidate of a query.
#[derive(Debug, Clone, Copy)]
struct Hit {
    tri: u32,
    q: DVec3,
    dist: f64,
    normal: DVec3,
    feature: Feature,
    keep: bool,
}

impl Hit {
    const EMPTY: Hit =
        Hit { tri: 0, q: DVec3::ZERO, dist: 0.0, normal: DVec3::ZERO, feature: Feature::Face, keep: false };

    #[inline]
    fn contact(&self, radius: f64, local_id: u32) -> MeshContact {
        MeshContact {
            triangle: self.tri,
            local_id,
            overlap_m: radius - self.dist,
            normal: self.normal,
            point: self.q,
            feature: self.feature,
        }
    }
}

/// The candidates of one query: the first apart (most queries have none or one, and filling
/// the array costs as much as the rest of the query), at most [`MAX_HITS`] (the closest).
struct Hits {
    first: Hit,
    more: Option<[Hit; MAX_HITS]>,
    n: usize,
}

impl Hits {
    #[inline]
    fn new() -> Self {
        Self { first: Hit::EMPTY, more: None, n: 0 }
    }

    #[inline]
    fn push(&mut self, hit: Hit) {
        if self.n == 0 {
            self.first = hit;
            self.n = 1;
            return;
        }
        let first = self.first;
        let hits = self.more.get_or_insert_with(|| {
            let mut a = [Hit::EMPTY; MAX_HITS];
            a[0] = first;
            a
        });
        if self.n < MAX_HITS {
            hits[self.n] = hit;
            self.n += 1;
        } else if let Some(w) = (0..self.n).max_by(|&a, &b| hits[a].dist.total_cmp(&hits[b].dist))
            && hits[w].dist > hit.dist
        {
            hits[w] = hit;
        }
    }
}

/// How a mesh wall moves.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum MeshMotion {
    /// Turns with the world's drum (its `theta` and `omega` about +y through the origin); the mesh
    /// frame is the drum frame. At rest at `theta = 0` when the world has no drum.
    Rotating,
    /// Translates: at world time `t` the mesh is displaced by `offset_m + velocity_m_s t`.
    Translating {
        /// Velocity (m/s).
        velocity_m_s: DVec3,
        /// Displacement at `t = 0` (m).
        offset_m: DVec3,
    },
}

/// A triangle mesh placed in the world, with its motion.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MeshWall {
    /// The mesh (its own frame).
    pub mesh: TriMesh,
    /// How it moves.
    pub motion: MeshMotion,
}

impl MeshWall {
    /// A mesh turning with the world's drum (an STL drum).
    pub fn rotating(mesh: TriMesh) -> Self {
        Self { mesh, motion: MeshMotion::Rotating }
    }

    /// A fixed mesh, at its own coordinates.
    pub fn fixed(mesh: TriMesh) -> Self {
        Self::translating(mesh, DVec3::ZERO, 0.0)
    }

    /// A mesh at its own coordinates at world time `now_s`, translating at `velocity_m_s` (m/s).
    pub fn translating(mesh: TriMesh, velocity_m_s: DVec3, now_s: f64) -> Self {
        Self { mesh, motion: MeshMotion::Translating { velocity_m_s, offset_m: -velocity_m_s * now_s } }
    }

    /// Displacement of a translating mesh at world time `time_s` (zero for a rotating one).
    pub fn displacement(&self, time_s: f64) -> DVec3 {
        match self.motion {
            MeshMotion::Rotating => DVec3::ZERO,
            MeshMotion::Translating { velocity_m_s, offset_m } => offset_m + velocity_m_s * time_s,
        }
    }

    /// The mesh in the lab frame (for visualisation): its vertices placed as the contacts see
    /// them, turned by the drum angle `theta` (rad) for a rotating mesh, displaced to world time
    /// `time_s` for a translating one; and its triangles (vertex indices).
    pub fn lab_triangles(&self, theta: f64, time_s: f64) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
        let pose = DrumPose::new(theta, 0.0);
        let shift = self.displacement(time_s);
        let vertices = self
            .mesh
            .vertices()
            .iter()
            .map(|&v| {
                let q = match self.motion {
                    MeshMotion::Rotating => pose.to_lab(v),
                    MeshMotion::Translating { .. } => v + shift,
                };
                [q.x, q.y, q.z]
            })
            .collect();
        (vertices, self.mesh.triangles().to_vec())
    }

    /// Appends the contacts of a sphere (centre `p_lab`, lab frame) with the mesh to `out` (not
    /// cleared), lab frame, with the wall velocity at the contact point and the ids
    /// `id_base + local id`. `drum` is the drum's pose (a rotating mesh takes it; `None`: at rest
    /// at `theta = 0`), `time_s` the world time (a translating mesh's position).
    pub fn add_contacts(
        &self,
        p_lab: DVec3,
        radius: f64,
        drum: Option<&DrumPose>,
        time_s: f64,
        id_base: u32,
        out: &mut WallContacts,
    ) {
        self.add_contacts_from(p_lab, radius, drum, time_s, id_base, None, out);
    }

    /// The mesh-frame point of the lab point `p_lab` (see [`MeshWall::add_contacts`] for `drum`
    /// and `time_s`).
    #[inline]
    pub(crate) fn mesh_frame_point(&self, p_lab: DVec3, drum: Option<&DrumPose>, time_s: f64) -> DVec3 {
        match (self.motion, drum) {
            (MeshMotion::Rotating, Some(pose)) => pose.to_drum(p_lab),
            _ => p_lab - self.displacement(time_s),
        }
    }

    /// [`MeshWall::add_contacts`] over the triangles `among` only (from [`TriMesh::candidates`]
    /// at a mesh-frame point close enough: see [`TriMesh::query_among`]); the same contacts.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn add_contacts_among(
        &self,
        p_lab: DVec3,
        radius: f64,
        drum: Option<&DrumPose>,
        time_s: f64,
        id_base: u32,
        among: &[u32],
        out: &mut WallContacts,
    ) {
        if !among.is_empty() {
            self.add_contacts_from(p_lab, radius, drum, time_s, id_base, Some(among), out);
        }
    }

    /// The contacts of the query over every triangle (`among = None`) or over `among`, placed in
    /// the lab frame.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    fn add_contacts_from(
        &self,
        p_lab: DVec3,
        radius: f64,
        drum: Option<&DrumPose>,
        time_s: f64,
        id_base: u32,
        among: Option<&[u32]>,
        out: &mut WallContacts,
    ) {
        fn query(mesh: &TriMesh, q: DVec3, radius: f64, among: Option<&[u32]>, emit: impl FnMut(&MeshContact)) {
            match among {
                Some(a) => mesh.query_among(q, radius, a, emit),
                None => mesh.query(q, radius, emit),
            }
        }
        match (self.motion, drum) {
            (MeshMotion::Rotating, Some(pose)) => query(&self.mesh, pose.to_drum(p_lab), radius, among, |c| {
                let contact_point = pose.to_lab(c.point);
                out.push(WallContact {
                    wall_id: id_base + c.local_id,
                    overlap_m: c.overlap_m,
                    normal: pose.to_lab(c.normal),
                    contact_point,
                    wall_velocity: pose.wall_velocity(contact_point),
                });
            }),
            _ => {
                // A rotating mesh without a drum rests at `theta = 0`: no shift, no motion.
                let (shift, v) = match self.motion {
                    MeshMotion::Rotating => (DVec3::ZERO, DVec3::ZERO),
                    MeshMotion::Translating { velocity_m_s, .. } => (self.displacement(time_s), velocity_m_s),
                };
                query(&self.mesh, p_lab - shift, radius, among, |c| {
                    out.push(WallContact {
                        wall_id: id_base + c.local_id,
                        overlap_m: c.overlap_m,
                        normal: c.normal,
                        contact_point: c.point + shift,
                        wall_velocity: v,
                    });
                });
            }
        }
    }
}

/// The wall ids of each mesh of a world (`meshes` in order): the first block starts at
/// [`MESH_WALL_ID_BASE`], each next one where the previous ends.
pub fn mesh_wall_ids(meshes: &[MeshWall]) -> Vec<Range<u32>> {
    let mut base = MESH_WALL_ID_BASE;
    meshes
        .iter()
        .map(|m| {
            let r = base..base + m.mesh.id_span();
            base = r.end;
            r
        })
        .collect()
}

/// Appends the contacts of a sphere with every mesh (see [`MeshWall::add_contacts`]).
#[inline]
pub(crate) fn add_mesh_contacts(
    meshes: &[MeshWall],
    p_lab: DVec3,
    radius: f64,
    drum: Option<&DrumPose>,
    time_s: f64,
    out: &mut WallContacts,
) {
    let mut base = MESH_WALL_ID_BASE;
    for m in meshes {
        m.add_contacts(p_lab, radius, drum, time_s, base, out);
        base += m.mesh.id_span();
    }
}

/// Whether `wall_id` belongs to a mesh that turns with the drum (`has_drum`: the world has one).
#[inline]
pub(crate) fn is_rotating_mesh_id(meshes: &[MeshWall], wall_id: u32, has_drum: bool) -> bool {
    if !has_drum || wall_id < MESH_WALL_ID_BASE {
        return false;
    }
    let mut base = MESH_WALL_ID_BASE;
    for m in meshes {
        let end = base + m.mesh.id_span();
        if wall_id < end {
            return wall_id >= base && m.motion == MeshMotion::Rotating;
        }
        base = end;
    }
    false
}

/// The size of a binary STL of `faces` triangles: an 80-byte header, the count (4 bytes), and
/// 50 bytes a triangle (normal, three vertices, attribute count).
fn binary_stl_size(faces: u64) -> u64 {
    84 + 50 * faces
}

/// The triangles (three vertices each, in the file's single precision) of an STL file, read
/// completely: a file whose size is that of a binary STL of the face count in its header
/// (`84 + 50 count` bytes) is binary, whatever its header says (many exporters start the header
/// with `solid`); any other file is read as ASCII (`solid [name]`, then `facet normal nx ny nz /
/// outer loop / vertex x y z` three times `/ endloop / endfacet`, ..., `endsolid [name]`; several
/// solids may follow each other). Refused, with the face or the line: a binary STL whose size
/// disagrees with its face count (truncated, or with trailing bytes), an ASCII STL with anything
/// but whitespace after its last `endsolid`, or cut short, a non-finite vertex, no face at all.
/// The facet normals are not used (the mesh takes its normals from the winding).
pub fn parse_stl(bytes: &[u8]) -> Result<Vec<[[f32; 3]; 3]>> {
    let size = bytes.len() as u64;
    let count = (bytes.len() >= 84).then(|| u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]));
    let text_start = bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(bytes);
    let first = text_start.iter().position(|b| !b.is_ascii_whitespace()).map(|k| &text_start[k..]);
    let looks_ascii =
        first.is_some_and(|t| t.starts_with(b"solid") && t.get(5).is_none_or(|b| b.is_ascii_whitespace()));
    if let Some(n) = count
        && binary_stl_size(u64::from(n)) == size
    {
        match parse_binary_stl(bytes, n as usize) {
            // (An ASCII file whose size happens to fit its bytes 80..84 is read as ASCII.)
            Err(_) if looks_ascii && parse_ascii_stl(text_start).is_ok() => {}
            r => return r,
        }
    }
    match (looks_ascii, count) {
        (true, _) => parse_ascii_stl(text_start).map_err(|e| match count {
            // A binary file whose header starts with `solid`, cut short or grown.
            Some(n) if std::str::from_utf8(text_start).is_err() => mesh_error(format!(
                "not an ASCII STL ({e}), and not a binary STL either: its header gives {n} faces, which take {} \
                 bytes, but the file has {size} (truncated, or trailing bytes)",
                binary_stl_size(u64::from(n))
            )),
            _ => e,
        }),
        (false, Some(n)) => Err(mesh_error(format!(
            "binary STL: its header gives {n} faces, which take {} bytes, but the file has {size} bytes ({}); the file \
             is truncated or has trailing bytes (an ASCII STL starts with `solid`)",
            binary_stl_size(u64::from(n)),
            if size < binary_stl_size(u64::from(n)) {
                format!("{} complete faces", (size - 84) / 50)
            } else {
                format!("{} bytes beyond the last face", size - binary_stl_size(u64::from(n)))
            }
        ))),
        (false, None) => Err(mesh_error(format!(
            "not an STL: {size} bytes, shorter than the 84 bytes of a binary STL's header, and no ASCII `solid`"
        ))),
    }
}

/// The `n` faces of a binary STL of exactly the right size.
fn parse_binary_stl(bytes: &[u8], n: usize) -> Result<Vec<[[f32; 3]; 3]>> {
    if n == 0 {
        return Err(mesh_error("binary STL: the file has no face (its header gives 0)".to_string()));
    }
    let mut faces = Vec::with_capacity(n);
    for (k, rec) in bytes[84..].chunks_exact(50).enumerate() {
        let f = |o: usize| f32::from_le_bytes([rec[o], rec[o + 1], rec[o + 2], rec[o + 3]]);
        let face = [0, 1, 2].map(|v| [0, 1, 2].map(|c| f(12 + 12 * v + 4 * c)));
        if let Some(v) = face.iter().position(|v| v.iter().any(|c| !c.is_finite())) {
            return Err(mesh_error(format!(
                "binary STL: face {} (of {n}) has a non-finite vertex {}: {:?}",
                k + 1,
                v + 1,
                face[v]
            )));
        }
        faces.push(face);
    }
    Ok(faces)
}

/// The faces of an ASCII STL (see [`parse_stl`]); errors name the line.
fn parse_ascii_stl(bytes: &[u8]) -> Result<Vec<[[f32; 3]; 3]>> {
    let text = std::str::from_utf8(bytes).map_err(|e| {
        let line = 1 + bytes[..e.valid_up_to()].iter().filter(|&&b| b == b'\n').count();
        mesh_error(format!("ASCII STL, line {line}: a byte that is not text (UTF-8)"))
    })?;
    // The tokens of each non-blank line, with its number.
    let lines: Vec<(usize, Vec<&str>)> = text
        .lines()
        .enumerate()
        .map(|(k, l)| (k + 1, l.split_whitespace().collect::<Vec<_>>()))
        .filter(|(_, t)| !t.is_empty())
        .collect();
    let bad = |line: usize, m: String| mesh_error(format!("ASCII STL, line {line}: {m}"));
    let mut at = 0;
    let mut next = |expect: &str| -> Result<(usize, &[&str])> {
        let l = lines.get(at).ok_or_else(|| {
            let last = lines.last().map_or(0, |l| l.0);
            mesh_error(format!("ASCII STL: the file ends after line {last}, where {expect} was expected (cut short?)"))
        })?;
        at += 1;
        Ok((l.0, &l.1))
    };
    let number = |line: usize, tok: &str| -> Result<f32> {
        tok.parse::<f32>().map_err(|_| bad(line, format!("'{tok}' is not a number")))
    };
    let (k, t) = next("`solid`")?;
    if t[0] != "solid" {
        return Err(bad(k, format!("expected `solid [name]`, found '{}'", t[0])));
    }
    let mut faces = Vec::new();
    let mut ended = false;
    loop {
        let expect = if ended { "`solid`" } else { "`facet normal` or `endsolid`" };
        let (k, t) = match next(expect) {
            Ok(l) => l,
            Err(_) if ended => break,
            Err(e) => return Err(e),
        };
        match t[0] {
            "solid" if ended => {
                ended = false;
                continue;
            }
            _ if ended => {
                return Err(bad(k, format!("'{}' after `endsolid`: trailing text", t.join(" "))));
            }
            "endsolid" => {
                ended = true;
                continue;
            }
            "facet" if t.len() == 5 && t[1] == "normal" => {
                for tok in &t[2..] {
                    number(k, tok)?;
                }
            }
            _ => {
                return Err(bad(k, format!("expected `facet normal nx ny nz` or `endsolid`, found '{}'", t.join(" "))));
            }
        }
        let face_no = faces.len() + 1;
        let (k, t) = next("`outer loop`")?;
        if t != ["outer", "loop"] {
            return Err(bad(k, format!("face {face_no}: expected `outer loop`, found '{}'", t.join(" "))));
        }
        let mut face = [[0.0f32; 3]; 3];
        for v in &mut face {
            let (k, t) = next("`vertex x y z`")?;
            if t.len() != 4 || t[0] != "vertex" {
                return Err(bad(k, format!("face {face_no}: expected `vertex x y z`, found '{}'", t.join(" "))));
            }
            for (c, tok) in v.iter_mut().zip(&t[1..]) {
                *c = number(k, tok)?;
                if !c.is_finite() {
                    return Err(bad(k, format!("face {face_no}: the vertex coordinate '{tok}' is not finite")));
                }
            }
        }
        for expect in ["endloop", "endfacet"] {
            let (k, t) = next(&format!("`{expect}`"))?;
            if t != [expect] {
                return Err(bad(k, format!("face {face_no}: expected `{expect}`, found '{}'", t.join(" "))));
            }
        }
        faces.push(face);
    }
    if faces.is_empty() {
        return Err(mesh_error("ASCII STL: the file has no face".to_string()));
    }
    Ok(faces)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The lab mill's drum (0.30 m x 0.30 m, 8 square lifters 10 mm high and wide, end caps) as
    /// a mesh.
    fn lab_drum_mesh() -> TriMesh {
        let drum = crate::walls::Drum::with_square_lifters(0.30, 0.30, 8, 0.010, 0.010).unwrap();
        let (v, t) = drum.triangulate(0.0, 96);
        TriMesh::new(v.into_iter().map(DVec3::from_array).collect(), t).unwrap()
    }

    /// A closed cylinder: 4 triangles a facet, shared vertices, the facets' middles at
    /// `r cos(pi / n)` from the axis, a sphere inside touching the shell where the circle says
    /// and the end plates; fewer than 3 facets or a negative size are refused.
    #[test]
    fn a_closed_cylinder_is_a_drum_with_end_plates() {
        let m = TriMesh::closed_cylinder(0.1, 0.2, 12).unwrap();
        assert_eq!(m.len(), 48);
        assert_eq!(m.vertices().len(), 2 * 12 + 2);
        let r_in = crate::mill::mesh_inner_radius_m(&m, 0.2);
        assert!((r_in - 0.1 * (std::f64::consts::PI / 12.0).cos()).abs() < 1e-12, "{r_in}");
        // A sphere of 10 mm against the middle of the facet at angle pi/12, and one on the end plate.
        let a = std::f64::consts::PI / 12.0;
        let p = DVec3::new(a.cos(), 0.0, a.sin()) * (r_in - 0.009) + DVec3::new(0.0, 0.1, 0.0);
        let c = contacts(&m, p, 0.01, None);
        assert_eq!(c.len(), 1, "{c:?}");
        assert!((c[0].overlap_m - 0.001).abs() < 1e-12);
        let c = contacts(&m, DVec3::new(0.0, 0.008, 0.0), 0.01, None);
        assert_eq!(c.len(), 1);
        assert!((c[0].overlap_m - 0.002).abs() < 1e-12 && (c[0].normal.y - 1.0).abs() < 1e-12, "{c:?}");
        assert!(TriMesh::closed_cylinder(0.1, 0.2, 2).is_err());
        assert!(TriMesh::closed_cylinder(-0.1, 0.2, 12).is_err());
    }

    fn contacts(m: &TriMesh, p: DVec3, r: f64, among: Option<&[u32]>) -> Vec<MeshContact> {
        let mut out = Vec::new();
        match among {
            Some(a) => m.query_among(p, r, a, |c| out.push(*c)),
            None => m.query(p, r, |c| out.push(*c)),
        }
        out
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(256))]

        /// The candidates at a point, with a margin, hold every contact of a sphere whose centre
        /// has moved less than the margin: `query_among` over them finds exactly what `query`
        /// finds (near the shell, the lifters, their corners and the end caps).
        #[test]
        fn candidates_within_a_margin_give_the_contacts_of_the_full_query(
            angle in 0.0..std::f64::consts::TAU,
            radial in 0.10..0.15f64,
            y in -0.005..0.305f64,
            r in 0.004..0.02f64,
            margin in 0.0..0.004f64,
            dir in (-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64),
            frac in 0.0..1.0f64,
        ) {
            let m = lab_drum_mesh();
            let p0 = DVec3::new(radial * angle.cos(), y, radial * angle.sin());
            let mut among = Vec::new();
            m.candidates(p0, r + margin, &mut among);
            let d = DVec3::new(dir.0, dir.1, dir.2);
            let off = if d.length() > 1e-9 { d.normalize() * (margin * frac) } else { DVec3::ZERO };
            let p = p0 + off;
            let full = contacts(&m, p, r, None);
            prop_assert_eq!(contacts(&m, p, r, Some(&among)), full);
        }
    }

    #[test]
    fn candidates_list_the_triangles_near_a_point_only() {
        let m = lab_drum_mesh();
        let mut among = Vec::new();
        // On the axis, mid-length: nothing within 10 cm.
        m.candidates(DVec3::new(0.0, 0.15, 0.0), 0.10, &mut among);
        assert!(among.is_empty());
        // Resting on the shell between two lifters, away from the ends: a few shell facets.
        let p = DVec3::new(0.0, 0.15, -0.15 + 0.0124);
        m.candidates(p, 0.0125 + 0.0025, &mut among);
        assert!(!among.is_empty() && among.len() < 12, "{among:?}");
        let mut sorted = among.clone();
        sorted.sort_unstable();
        sorted.dedup();
        assert_eq!(sorted.len(), among.len(), "each triangle once");
        assert!(!contacts(&m, p, 0.0125, Some(&among)).is_empty());
    }

    fn tri(a: DVec3, b: DVec3, c: DVec3) -> TriGeom {
        TriGeom { a, b, c, ab: b - a, ac: c - a, normal: (b - a).cross(c - a).normalize() }
    }

    #[test]
    fn closest_point_regions() {
        let t = tri(DVec3::ZERO, DVec3::X, DVec3::Y);
        let z = DVec3::new(0.0, 0.0, 0.3);
        let (q, f) = t.closest_point(DVec3::new(0.2, 0.2, 0.0) + z);
        assert_eq!(f, Feature::Face);
        assert!(q.distance(DVec3::new(0.2, 0.2, 0.0)) < 1e-15);
        assert_eq!(t.closest_point(DVec3::new(-1.0, -1.0, 0.0) + z), (DVec3::ZERO, Feature::Vertex(0)));
        assert_eq!(t.closest_point(DVec3::new(2.0, -0.5, 0.0) + z), (DVec3::X, Feature::Vertex(1)));
        assert_eq!(t.closest_point(DVec3::new(-0.5, 2.0, 0.0) + z), (DVec3::Y, Feature::Vertex(2)));
        assert_eq!(t.closest_point(DVec3::new(0.5, -1.0, 0.0) + z), (DVec3::new(0.5, 0.0, 0.0), Feature::Edge(0)));
        assert_eq!(t.closest_point(DVec3::new(-1.0, 0.25, 0.0) + z), (DVec3::new(0.0, 0.25, 0.0), Feature::Edge(2)));
        let (q, f) = t.closest_point(DVec3::new(1.0, 1.0, 0.0) + z);
        assert_eq!(f, Feature::Edge(1));
        assert!(q.distance(DVec3::new(0.5, 0.5, 0.0)) < 1e-15);
    }

    #[test]
    fn patches_split_at_sharp_edges_only() {
        // A flat square (2 triangles) and a face folded up by 90 degrees along x = 1.
        let v = vec![
            DVec3::new(0.0, 0.0, 0.0),
            DVec3::new(1.0, 0.0, 0.0),
            DVec3::new(1.0, 1.0, 0.0),
            DVec3::new(0.0, 1.0, 0.0),
            DVec3::new(1.0, 0.0, 1.0),
        ];
        let m = TriMesh::new(v, vec![[0, 1, 2], [0, 2, 3], [1, 4, 2]]).unwrap();
        assert_eq!(m.patches(), 2);
        assert_eq!(m.patch(0), m.patch(1));
        assert_ne!(m.patch(0), m.patch(2));
        assert_eq!(m.neighbours(0), [None, Some(2), Some(1)]);
        assert_eq!(m.id_span(), 5);
    }
}
