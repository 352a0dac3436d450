//! Triangle-mesh walls: STL parsing, the one-contact rule on flat and curved meshes, restitution
//! against a face, rotating and translating meshes, and a world with an STL drum.

use comminute_dem::contact::{ElasticMaterial, NormalModel, PairParams, RollingModel};
use comminute_dem::events::CollisionKind;
use comminute_dem::mesh::{MESH_WALL_ID_BASE, MeshMotion, MeshWall, TriMesh, mesh_wall_ids};
use comminute_dem::walls::{Drum, DrumPose, Plane, WallContacts};
use comminute_dem::world::{DrumState, World};
use glam::DVec3;

const R: f64 = 0.0125;
const RHO: f64 = 7800.0;

fn params(e: f64, mu_s: f64, mu_r: f64, rolling: RollingModel) -> PairParams {
    let s = ElasticMaterial::ct13_steel();
    PairParams::mix(&s, &s, e, mu_s, mu_r, NormalModel::HertzMindlin, rolling).unwrap()
}

fn ascii_stl(tris: &[[DVec3; 3]]) -> String {
    let mut s = String::from("solid test\n");
    for t in tris {
        let n = (t[1] - t[0]).cross(t[2] - t[0]).normalize();
        s += &format!("  facet normal {:e} {:e} {:e}\n    outer loop\n", n.x, n.y, n.z);
        for v in t {
            s += &format!("      vertex {:.9e} {:.9e} {:.9e}\n", v.x as f32, v.y as f32, v.z as f32);
        }
        s += "    endloop\n  endfacet\n";
    }
    s + "endsolid test\n"
}

fn binary_stl(tris: &[[DVec3; 3]]) -> Vec<u8> {
    let mut b = vec![0u8; 80];
    b.extend_from_slice(&(tris.len() as u32).to_le_bytes());
    for t in tris {
        let n = (t[1] - t[0]).cross(t[2] - t[0]).normalize();
        for x in [n, t[0], t[1], t[2]] {
            for c in [x.x, x.y, x.z] {
                b.extend_from_slice(&(c as f32).to_le_bytes());
            }
        }
        b.extend_from_slice(&0u16.to_le_bytes());
    }
    b
}

/// The 12 triangles of an axis-aligned box, outward normals.
fn box_triangles(lo: DVec3, hi: DVec3) -> Vec<[DVec3; 3]> {
    let c = |i: usize| {
        DVec3::new(
            if i & 1 == 0 { lo.x } else { hi.x },
            if i & 2 == 0 { lo.y } else { hi.y },
            if i & 4 == 0 { lo.z } else { hi.z },
        )
    };
    let quads = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]];
    quads.iter().flat_map(|q| [[c(q[0]), c(q[1]), c(q[2])], [c(q[0]), c(q[2]), c(q[3])]]).collect()
}

/// A flat square mesh in z = 0: `n x n` squares of side `h` from `(x0, y0)`, each cut along a
/// diagonal (alternating), shared vertices.
fn plane_mesh(n: usize, h: f64, x0: f64, y0: f64) -> TriMesh {
    let mut v = Vec::new();
    for j in 0..=n {
        for i in 0..=n {
            v.push(DVec3::new(x0 + i as f64 * h, y0 + j as f64 * h, 0.0));
        }
    }
    let id = |i: usize, j: usize| (j * (n + 1) + i) as u32;
    let mut t = Vec::new();
    for j in 0..n {
        for i in 0..n {
            let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
            if (i + j) % 2 == 0 {
                t.push([a, b, c]);
                t.push([a, c, d]);
            } else {
                t.push([a, b, d]);
                t.push([b, c, d]);
            }
        }
    }
    TriMesh::new(v, t).unwrap()
}

/// The shell of a cylinder about +y (radius `r`, y in [0, l]) as `n` flat facets (vertices on
/// the circle, `m` triangles pairs along the length), normals pointing in, as STL triangles.
fn cylinder_triangles(r: f64, l: f64, n: usize, m: usize) -> Vec<[DVec3; 3]> {
    let p = |k: usize, j: usize| {
        let a = std::f64::consts::TAU * (k % n) as f64 / n as f64;
        DVec3::new(r * a.cos(), l * j as f64 / m as f64, r * a.sin())
    };
    let mut t = Vec::new();
    for k in 0..n {
        for j in 0..m {
            // (p(k,j), p(k+1,j), p(k+1,j+1)): normal (dtheta x dy) points inwards.
            t.push([p(k, j), p(k + 1, j), p(k + 1, j + 1)]);
            t.push([p(k, j), p(k + 1, j + 1), p(k, j + 1)]);
        }
    }
    t
}

fn contacts_of(wall: &MeshWall, p: DVec3, r: f64, pose: Option<&DrumPose>, t: f64) -> WallContacts {
    let mut out = WallContacts::default();
    wall.add_contacts(p, r, pose, t, MESH_WALL_ID_BASE, &mut out);
    out
}

#[test]
fn ascii_and_binary_stl_of_a_box_parse_to_the_same_mesh() {
    let tris = box_triangles(DVec3::new(-0.05, 0.0, -0.02), DVec3::new(0.05, 0.1, 0.03));
    let ascii = TriMesh::from_stl_bytes(ascii_stl(&tris).as_bytes(), 1.0).unwrap();
    let binary = TriMesh::from_stl_bytes(&binary_stl(&tris), 1.0).unwrap();
    assert_eq!(ascii.len(), 12);
    assert_eq!(ascii.vertices().len(), 8);
    assert_eq!(ascii.vertices(), binary.vertices());
    assert_eq!(ascii.triangles(), binary.triangles());
    // Six faces of two coplanar triangles each; every edge has one neighbour.
    assert_eq!(ascii.patches(), 6);
    for t in 0..12 {
        assert!(ascii.neighbours(t).iter().all(Option::is_some));
    }
    let (lo, hi) = ascii.bounds();
    assert!((lo - DVec3::new(-0.05, 0.0, -0.02)).abs().max_element() < 1e-8);
    assert!((hi - DVec3::new(0.05, 0.1, 0.03)).abs().max_element() < 1e-8);
    // The same box written in mm, read with scale 1e-3.
    let mm: Vec<[DVec3; 3]> = tris.iter().map(|t| t.map(|v| v * 1e3)).collect();
    let scaled = TriMesh::from_stl_bytes(&binary_stl(&mm), 1e-3).unwrap();
    let (lo_mm, hi_mm) = scaled.bounds();
    assert!((lo_mm - lo).abs().max_element() < 1e-8 && (hi_mm - hi).abs().max_element() < 1e-8);
    // Not an STL.
    assert!(TriMesh::from_stl_bytes(b"solid x\n facet nonsense\n", 1.0).is_err());
    assert!(TriMesh::from_stl_bytes(ascii_stl(&tris).as_bytes(), 0.0).is_err());
}

#[test]
fn a_binary_stl_whose_face_count_disagrees_with_its_size_is_refused() {
    let tris = box_triangles(DVec3::new(-0.05, 0.0, -0.02), DVec3::new(0.05, 0.1, 0.03));
    let full = binary_stl(&tris);
    assert_eq!(TriMesh::from_stl_bytes(&full, 1.0).unwrap().len(), 12);
    // The header says 6 faces, the file holds 12: half a box loaded before.
    let mut half = full.clone();
    half[80..84].copy_from_slice(&6u32.to_le_bytes());
    let e = TriMesh::from_stl_bytes(&half, 1.0).unwrap_err().to_string();
    assert!(e.contains("6 faces") && e.contains("384 bytes") && e.contains("684"), "{e}");
    assert!(e.contains("300 bytes beyond the last face"), "{e}");
    // Truncated in the middle of face 8.
    let cut = &full[..84 + 50 * 7 + 20];
    let e = TriMesh::from_stl_bytes(cut, 1.0).unwrap_err().to_string();
    assert!(e.contains("12 faces") && e.contains("7 complete faces"), "{e}");
    // No face, and a non-finite vertex (face 3, vertex 2).
    assert!(TriMesh::from_stl_bytes(&[0u8; 84], 1.0).unwrap_err().to_string().contains("no face"));
    let mut nan = full.clone();
    nan[84 + 2 * 50 + 24..84 + 2 * 50 + 28].copy_from_slice(&f32::NAN.to_le_bytes());
    let e = TriMesh::from_stl_bytes(&nan, 1.0).unwrap_err().to_string();
    assert!(e.contains("face 3") && e.contains("vertex 2"), "{e}");
}

#[test]
fn an_ascii_stl_with_a_bare_solid_and_a_binary_stl_whose_header_says_solid_both_load() {
    let tris = box_triangles(DVec3::new(-0.05, 0.0, -0.02), DVec3::new(0.05, 0.1, 0.03));
    let reference = TriMesh::from_stl_bytes(&binary_stl(&tris), 1.0).unwrap();
    // `solid` with no name, and `endsolid` alone.
    let ascii = ascii_stl(&tris).replace("solid test", "solid");
    assert!(ascii.starts_with("solid\n") && ascii.ends_with("endsolid\n"));
    let m = TriMesh::from_stl_bytes(ascii.as_bytes(), 1.0).unwrap();
    assert_eq!((m.vertices(), m.triangles()), (reference.vertices(), reference.triangles()));
    // A binary file whose 80-byte header starts with `solid` (as many exporters write it).
    let mut binary = binary_stl(&tris);
    binary[..22].copy_from_slice(b"solid exported by CAD ");
    let m = TriMesh::from_stl_bytes(&binary, 1.0).unwrap();
    assert_eq!((m.vertices(), m.triangles()), (reference.vertices(), reference.triangles()));
    // ... and the same cut short is refused, naming both readings.
    let e = TriMesh::from_stl_bytes(&binary[..binary.len() - 50], 1.0).unwrap_err().to_string();
    assert!(e.contains("not a binary STL either") && e.contains("12 faces"), "{e}");
}

#[test]
fn an_ascii_stl_is_read_to_its_end_or_refused_with_the_line() {
    let tris = box_triangles(DVec3::new(-0.05, 0.0, -0.02), DVec3::new(0.05, 0.1, 0.03));
    let ascii = ascii_stl(&tris);
    let lines = ascii.lines().count();
    // Trailing text after `endsolid`.
    let e = TriMesh::from_stl_bytes(format!("{ascii}garbage here\n").as_bytes(), 1.0).unwrap_err().to_string();
    assert!(e.contains(&format!("line {}", lines + 1)) && e.contains("trailing"), "{e}");
    // Cut short inside face 5 (no `endsolid`).
    let cut: String = ascii.lines().take(1 + 4 * 7 + 3).map(|l| format!("{l}\n")).collect();
    let e = TriMesh::from_stl_bytes(cut.as_bytes(), 1.0).unwrap_err().to_string();
    assert!(e.contains("cut short") && e.contains(&format!("line {}", 1 + 4 * 7 + 3)), "{e}");
    // A non-finite vertex on line 4 (face 1), a word where a number belongs.
    let mut l: Vec<String> = ascii.lines().map(str::to_string).collect();
    l[3] = "      vertex inf 0 0".into();
    let e = TriMesh::from_stl_bytes(l.join("\n").as_bytes(), 1.0).unwrap_err().to_string();
    assert!(e.contains("line 4") && e.contains("face 1") && e.contains("not finite"), "{e}");
    l[3] = "      vertex 0 zero 0".into();
    let e = TriMesh::from_stl_bytes(l.join("\n").as_bytes(), 1.0).unwrap_err().to_string();
    assert!(e.contains("line 4") && e.contains("'zero' is not a number"), "{e}");
    // No face; two solids one after the other are one mesh.
    assert!(TriMesh::from_stl_bytes(b"solid a\nendsolid a\n", 1.0).unwrap_err().to_string().contains("no face"));
    let two = format!("{}{}", ascii_stl(&tris[..6]), ascii_stl(&tris[6..]));
    assert_eq!(TriMesh::from_stl_bytes(two.as_bytes(), 1.0).unwrap().len(), 12);
}

#[test]
fn the_reference_lab_mill_stl_parses_when_present() {
    let path =
        concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/benchmarks/liggghts/meshes/mill_D300_L300_8sq10.stl");
    let Ok(bytes) = std::fs::read(path) else {
        eprintln!("skipped: {path} not found");
        return;
    };
    let m = TriMesh::from_stl_bytes(&bytes, 1.0).unwrap();
    assert_eq!(m.len(), 1104);
    let (lo, hi) = m.bounds();
    assert!((hi.x - 0.15).abs() < 1e-6 && (lo.x + 0.15).abs() < 1e-6, "{lo} {hi}");
    assert!(lo.y.abs() < 1e-9 && (hi.y - 0.30).abs() < 1e-6);
    // Shell (one patch through its 4.5-degree seams), 2 end plates, 8 lifters of a top and two
    // sides each.
    assert_eq!(m.patches(), 1 + 2 + 8 * 3);
}

#[test]
fn a_sphere_on_a_plane_of_many_triangles_has_one_contact_everywhere() {
    let wall = MeshWall::fixed(plane_mesh(8, 0.02, -0.08, -0.08));
    let delta = 1e-5;
    let spots = [
        (0.013, 0.007),         // inside a face
        (0.0, 0.0),             // on a vertex shared by 8 triangles
        (0.02, 0.031),          // on an edge along y
        (0.01, 0.01),           // on a diagonal
        (0.0200001, 0.0399999), // next to a vertex
        (1e-13, -1e-13),        // next to a vertex, within rounding
        (0.0, 0.013),           // on an edge, half-way
    ];
    for (x, y) in spots {
        let p = DVec3::new(x, y, R - delta);
        let c = contacts_of(&wall, p, R, None, 0.0);
        assert_eq!(c.len(), 1, "at ({x}, {y}): {:?}", c.as_slice());
        let c = c.as_slice()[0];
        // (1e-10: within 1e-13 m of a vertex, any of the coincident points may be the one kept,
        // which tilts the normal by up to 1e-13 / R)
        assert!((c.normal - DVec3::Z).length() < 1e-10, "at ({x}, {y}): {c:?}");
        assert!((c.overlap_m - delta).abs() < 1e-15);
        assert!((c.contact_point - DVec3::new(x, y, 0.0)).length() < 1e-12);
        assert_eq!(c.wall_id, MESH_WALL_ID_BASE, "one patch, one id");
        assert_eq!(c.wall_velocity, DVec3::ZERO);
        // The same from below: the triangles are two-sided.
        let c = contacts_of(&wall, DVec3::new(x, y, -(R - delta)), R, None, 0.0);
        assert_eq!(c.len(), 1);
        assert!((c.as_slice()[0].normal + DVec3::Z).length() < 1e-10);
    }
    // Beyond the mesh's edge the free edge is a rounded edge; far away nothing.
    let c = contacts_of(&wall, DVec3::new(0.085, 0.0, 0.005), R, None, 0.0);
    assert_eq!(c.len(), 1);
    assert!((c.as_slice()[0].normal - DVec3::new(0.005, 0.0, 0.005).normalize()).length() < 1e-9);
    assert!(contacts_of(&wall, DVec3::new(0.0, 0.0, R + 1e-6), R, None, 0.0).is_empty());
    assert!(contacts_of(&wall, DVec3::new(1.0, 0.0, 0.0), R, None, 0.0).is_empty());
}

/// Two worlds, a `Plane` at z = 0 and a plane mesh, with one ball.
fn plane_and_mesh_worlds(mesh: TriMesh, p0: DVec3, v0: DVec3, w0: DVec3, dt: f64) -> (World, World) {
    let p = params(0.35, 0.34, 0.05, RollingModel::Edem);
    let mut a = World::new(dt, p, p);
    a.planes.push(Plane::new(DVec3::ZERO, DVec3::Z).unwrap());
    let mut b = World::new(dt, p, p);
    b.meshes.push(MeshWall::fixed(mesh));
    for w in [&mut a, &mut b] {
        w.add_sphere(p0, v0, R, RHO, 0);
        w.omega[0] = w0;
    }
    (a, b)
}

#[test]
fn a_ball_bouncing_and_rolling_on_a_triangulated_plane_feels_exactly_the_plane() {
    // Dropped with spin and drift over a plane of 20 mm triangles: it bounces, slides, rolls
    // across dozens of edges and vertices.
    let (mut a, mut b) = plane_and_mesh_worlds(
        plane_mesh(16, 0.02, -0.16, -0.16),
        DVec3::new(-0.05, -0.03, R + 0.002),
        DVec3::new(0.6, 0.35, 0.0),
        DVec3::new(3.0, -20.0, 5.0),
        2e-6,
    );
    let mut max_dz: f64 = 0.0;
    for _ in 0..100 {
        a.run(1000).unwrap();
        b.run(1000).unwrap();
        max_dz = max_dz.max((a.pos[0] - b.pos[0]).length());
        assert_eq!(a.totals.wall_contact_steps, b.totals.wall_contact_steps, "one contact per step, as the plane");
    }
    assert!(a.pos[0].x > 0.0, "it crossed the mesh: {}", a.pos[0]);
    assert!(max_dz < 1e-12, "the mesh ball departs from the plane ball by {max_dz} m");
    assert!((a.vel[0] - b.vel[0]).length() < 1e-9 && (a.omega[0] - b.omega[0]).length() < 1e-7);
    assert_eq!(a.totals.e_tangential.to_bits() > 0, b.totals.e_tangential.to_bits() > 0);
    assert!((a.totals.e_tangential - b.totals.e_tangential).abs() < 1e-9 * a.totals.e_tangential.abs().max(1e-9));
    // The same collision events: the bounces, not one more for each triangle crossed.
    let (ea, eb) = (a.take_events(), b.take_events());
    assert!(!ea.is_empty());
    assert_eq!(ea.len(), eb.len());
}

#[test]
fn a_ball_rolling_across_the_edge_between_coplanar_triangles_feels_no_bump() {
    // Resting overlap under gravity, rolling without slip at 0.5 m/s across a strip of 10 mm
    // triangles (edges every 5-10 mm, vertices on its path).
    let m = 4.0 / 3.0 * std::f64::consts::PI * R.powi(3) * RHO;
    let p = params(0.35, 0.34, 0.0, RollingModel::None);
    let delta = (m * 9.81 / (4.0 / 3.0 * p.e_star * R.sqrt())).powf(2.0 / 3.0);
    let (mut a, mut b) = plane_and_mesh_worlds(
        plane_mesh(30, 0.01, -0.05, -0.15),
        DVec3::new(-0.02, 0.0, R - delta),
        DVec3::new(0.5, 0.0, 0.0),
        DVec3::new(0.0, 0.5 / R, 0.0),
        2e-6,
    );
    for w in [&mut a, &mut b] {
        w.ball_wall = p;
    }
    let (mut max_dz, mut max_dvz): (f64, f64) = (0.0, 0.0);
    for _ in 0..100_000 {
        a.step().unwrap();
        b.step().unwrap();
        max_dz = max_dz.max((a.pos[0].z - b.pos[0].z).abs());
        max_dvz = max_dvz.max((a.vel[0].z - b.vel[0].z).abs());
    }
    assert!(b.pos[0].x > 0.07, "rolled to x = {} m", b.pos[0].x);
    assert!(max_dz < 1e-15 && max_dvz < 1e-12, "bump: dz {max_dz} m, dvz {max_dvz} m/s");
    assert!((a.vel[0].x - b.vel[0].x).abs() < 1e-12);
    // One contact throughout, never ended: the tangential history was kept across every edge.
    assert_eq!(b.totals.wall_contact_steps, b.totals.steps);
    assert!(b.take_events().is_empty());
}

#[test]
fn head_on_sphere_against_a_mesh_face_rebounds_with_the_restitution() {
    // As the plane test of tests/verification.rs, hitting the vertex where 8 triangles meet.
    for spot in [DVec3::new(0.0, 0.0, 0.0), DVec3::new(0.0047, -0.0013, 0.0)] {
        let p = params(0.35, 0.0, 0.0, RollingModel::None);
        let mut w = World::new(1.5e-6, p, p);
        w.gravity = DVec3::ZERO;
        w.meshes.push(MeshWall::fixed(plane_mesh(4, 0.02, -0.04, -0.04)));
        w.add_sphere(spot + DVec3::new(0.0, 0.0, R + 1e-4), DVec3::new(0.0, 0.0, -1.0), R, RHO, 0);
        let ke0 = w.kinetic_energy();
        let mut events = Vec::new();
        for _ in 0..2000 {
            w.step().unwrap();
            events.extend(w.take_events());
        }
        assert!((w.vel[0].z / 0.35 - 1.0).abs() < 0.01, "rebound {}", w.vel[0].z);
        assert!(w.vel[0].x.abs() < 1e-12 && w.vel[0].y.abs() < 1e-12);
        assert_eq!(events.len(), 1);
        assert_eq!(events[0].kind, CollisionKind::BallWall);
        assert_eq!(events[0].j, MESH_WALL_ID_BASE);
        let lost = ke0 - w.kinetic_energy();
        assert!((events[0].e_normal_j / lost - 1.0).abs() < 0.01);
    }
}

#[test]
fn a_sphere_in_an_stl_cylinder_touching_the_shell_gets_the_facet_normal() {
    // 80 facets, 4.5 degrees apart as the reference drum's: one patch (curvature 5 degrees).
    let (rc, l, n) = (0.15, 0.3, 80);
    let mesh = TriMesh::from_stl_bytes(ascii_stl(&cylinder_triangles(rc, l, n, 3)).as_bytes(), 1.0).unwrap();
    assert_eq!(mesh.len(), 480);
    assert_eq!(mesh.patches(), 1);
    let wall = MeshWall::fixed(mesh);
    let step = std::f64::consts::TAU / n as f64;
    let apothem = rc * (0.5 * step).cos();
    let delta = 2e-5;
    let radial = |phi: f64| DVec3::new(phi.cos(), 0.0, phi.sin());
    for k in [0, 7, 19, 20, 41, 60, 79] {
        // Mid-facet: the facet's inward normal and the overlap with its plane.
        let phi = (k as f64 + 0.5) * step;
        let p = radial(phi) * (apothem - R + delta) + DVec3::new(0.0, 0.17, 0.0);
        let c = contacts_of(&wall, p, R, None, 0.0);
        assert_eq!(c.len(), 1, "facet {k}");
        let c = c.as_slice()[0];
        // (f32 vertices: the facet normal is good to ~1e-6)
        assert!((c.normal + radial(phi)).length() < 1e-5, "facet {k}: normal {}", c.normal);
        assert!((c.overlap_m - delta).abs() < 5e-8, "facet {k}: overlap {}", c.overlap_m);
        assert!((c.contact_point + c.normal * (R - c.overlap_m) - p).length() < 1e-12);
        assert_eq!(c.wall_id, MESH_WALL_ID_BASE);
        // On the seam at the facet's start: it touches both facets, and feels the shell once.
        let phi = k as f64 * step;
        let p = radial(phi) * ((apothem - R + delta) / (0.5 * step).cos()) + DVec3::new(0.0, 0.11, 0.0);
        let c = contacts_of(&wall, p, R, None, 0.0);
        assert_eq!(c.len(), 1, "seam {k}: {:?}", c.as_slice());
        let c = c.as_slice()[0];
        assert!((c.overlap_m - delta).abs() < 5e-8);
        assert!(c.normal.dot(-radial(phi)) > (0.5 * step).cos() - 1e-6);
        // Just off the seam, the deeper facet.
        let p = radial(phi + 0.1 * step) * ((apothem - R + delta) / (0.5 * step).cos());
        let c = contacts_of(&wall, p, R, None, 0.0);
        assert_eq!(c.len(), 1);
        assert!((c.as_slice()[0].normal + radial(phi + 0.5 * step)).length() < 1e-5);
    }
    assert!(contacts_of(&wall, DVec3::new(0.0, 0.15, -0.1), R, None, 0.0).is_empty());
}

#[test]
fn a_rotating_mesh_contact_moves_with_the_drum_at_omega_cross_r() {
    let n = 80;
    let step = std::f64::consts::TAU / n as f64;
    let mesh = TriMesh::from_triangles(&cylinder_triangles(0.15, 0.3, n, 1)).unwrap();
    let wall = MeshWall::rotating(mesh);
    let apothem = 0.15 * (0.5 * step).cos();
    let (theta, omega) = (0.7, 5.744);
    let pose = DrumPose::new(theta, omega);
    // Facet 13 of the drum frame is seen in the lab at its drum angle minus theta.
    let phi_lab = 13.5 * step - theta;
    let radial = DVec3::new(phi_lab.cos(), 0.0, phi_lab.sin());
    let p = radial * (apothem - R + 1e-5) + DVec3::new(0.0, 0.2, 0.0);
    let c = contacts_of(&wall, p, R, Some(&pose), 0.0);
    assert_eq!(c.len(), 1);
    let c = c.as_slice()[0];
    assert!((c.normal + radial).length() < 1e-6, "normal {}", c.normal);
    assert!((c.overlap_m - 1e-5).abs() < 1e-9);
    let v_expected = DVec3::new(0.0, omega, 0.0).cross(c.contact_point);
    assert!((c.wall_velocity - v_expected).length() < 1e-12, "{} vs {v_expected}", c.wall_velocity);
    assert!(c.wall_velocity.length() > 0.8, "{}", c.wall_velocity);
    assert!((c.contact_point + c.normal * (R - c.overlap_m) - p).length() < 1e-12);
    // Without a drum the mesh is at rest at theta = 0: the same lab point now sees facet 13.5 - 0.7/step.
    let c0 = contacts_of(&wall, p, R, None, 0.0);
    assert!(c0.iter().all(|c| c.wall_velocity == DVec3::ZERO));
}

#[test]
fn a_translating_mesh_moves_and_pushes() {
    let v = DVec3::new(0.0, 0.0, 0.2);
    let wall = MeshWall::translating(plane_mesh(4, 0.02, -0.04, -0.04), v, 0.0);
    assert_eq!(wall.motion, MeshMotion::Translating { velocity_m_s: v, offset_m: DVec3::ZERO });
    let c = contacts_of(&wall, DVec3::new(0.001, 0.002, 0.002 + R - 1e-5), R, None, 0.01);
    assert_eq!(c.len(), 1);
    let c = c.as_slice()[0];
    assert!((c.overlap_m - 1e-5).abs() < 1e-12 && (c.contact_point.z - 0.002).abs() < 1e-15);
    assert_eq!(c.wall_velocity, v);
    // It hits a ball at rest: the ball leaves at (1 + e) v.
    let p = params(0.35, 0.0, 0.0, RollingModel::None);
    let mut w = World::new(1.5e-6, p, p);
    w.gravity = DVec3::ZERO;
    w.meshes.push(wall);
    w.add_sphere(DVec3::new(0.0, 0.0, R + 1e-4), DVec3::ZERO, R, RHO, 0);
    w.run(4000).unwrap();
    assert!((w.vel[0].z / (1.35 * 0.2) - 1.0).abs() < 0.01, "{}", w.vel[0].z);
    // Two meshes: consecutive id blocks.
    let ids =
        mesh_wall_ids(&[MeshWall::fixed(plane_mesh(2, 0.1, 0.0, 0.0)), MeshWall::fixed(plane_mesh(1, 0.1, 0.0, 0.0))]);
    assert_eq!(ids, vec![MESH_WALL_ID_BASE..MESH_WALL_ID_BASE + 9, MESH_WALL_ID_BASE + 9..MESH_WALL_ID_BASE + 12]);
}

/// One ball dropped onto the bottom of a turning smooth drum: analytic, or an STL drum of 720
/// facets turning with the drum state (analytic walls off).
fn single_ball_drum(stl: bool) -> World {
    let p = params(0.35, 0.34, 0.1, RollingModel::Edem);
    let mut w = World::new(5e-6, p, p);
    let mut drum = Drum::smooth(0.3, 0.3).unwrap();
    if stl {
        drum = drum.without_walls();
        w.meshes.push(MeshWall::rotating(TriMesh::from_triangles(&cylinder_triangles(0.15, 0.3, 720, 1)).unwrap()));
    }
    w.drum = Some(DrumState { drum, theta: 0.0, omega: 3.0 });
    w.add_sphere(DVec3::new(0.01, 0.15, -(0.15 - R) + 2e-5), DVec3::ZERO, R, RHO, 0);
    w
}

#[test]
fn the_torque_of_a_rotating_stl_drum_is_the_drum_torque() {
    let (mut a, mut b) = (single_ball_drum(false), single_ball_drum(true));
    a.run(30_000).unwrap();
    b.run(30_000).unwrap();
    let (ta, tb) = (a.totals.drum_torque_integral, b.totals.drum_torque_integral);
    assert!(ta.abs() > 1e-4, "the ball drags on the shell: {ta}");
    assert!((tb / ta - 1.0).abs() < 0.03, "analytic {ta} N m s, STL {tb} N m s");
    // Power two ways: torque and work of the moving wall.
    let power_torque = -tb * 3.0;
    assert!((b.totals.wall_work / power_torque - 1.0).abs() < 2e-3, "{} vs {power_torque}", b.totals.wall_work);
    assert!((a.pos[0] - b.pos[0]).length() < 1e-3, "{} vs {}", a.pos[0], b.pos[0]);
    // A drum without walls and without a mesh holds nothing.
    let mut empty = single_ball_drum(true);
    empty.meshes.clear();
    empty.run(2000).unwrap();
    assert_eq!(empty.totals.wall_contact_steps, 0);
}

#[test]
fn a_world_with_a_mesh_resumes_from_a_checkpoint_exactly() {
    let mut whole = single_ball_drum(true);
    whole.run(4000).unwrap();
    let mut first = single_ball_drum(true);
    first.run(2000).unwrap();
    let text = serde_json::to_string(&first).unwrap();
    let mut resumed: World = serde_json::from_str(&text).unwrap();
    assert_eq!(resumed.meshes.len(), 1);
    assert_eq!(resumed.meshes[0].mesh.triangles(), first.meshes[0].mesh.triangles());
    assert_eq!(resumed.meshes[0].mesh.cell_size(), first.meshes[0].mesh.cell_size());
    resumed.run(2000).unwrap();
    assert_eq!(whole.pos, resumed.pos);
    assert_eq!(whole.vel, resumed.vel);
    assert_eq!(whole.totals, resumed.totals);
    // An old checkpoint without the field reads as a world without meshes.
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v.as_object_mut().unwrap().remove("meshes");
    v["drum"]["drum"].as_object_mut().unwrap().remove("analytic_walls");
    let old: World = serde_json::from_value(v).unwrap();
    assert!(old.meshes.is_empty() && old.drum.as_ref().unwrap().drum.analytic_walls);
}

#[test]
fn contacts_do_not_depend_on_the_grid() {
    // A cylinder with a box inside (convex edges and corners), queried on a lattice of spheres
    // with grids of one cell per query, several cells per query, and one cell for everything
    // (brute force).
    let mut tris = cylinder_triangles(0.15, 0.3, 80, 3);
    tris.extend(box_triangles(DVec3::new(0.09, 0.05, -0.03), DVec3::new(0.14, 0.12, 0.02)));
    let base = TriMesh::from_triangles(&tris).unwrap();
    let grids = [(0.01, 0.0125), (0.029, 0.0), (0.004, 0.003), (0.5, 0.5)];
    let walls: Vec<MeshWall> =
        grids.iter().map(|&(c, r)| MeshWall::fixed(base.clone().with_grid(c, r).unwrap())).collect();
    let brute = MeshWall::fixed(base.clone().with_grid(0.5, 0.5).unwrap());
    assert_eq!(brute.mesh.cell_size(), 0.5);
    let mut touching = 0;
    for i in 0..40 {
        for j in 0..40 {
            for k in 0..6 {
                let p = DVec3::new(
                    -0.16 + 0.32 * i as f64 / 39.0,
                    -0.01 + 0.065 * k as f64,
                    -0.16 + 0.32 * j as f64 / 39.0,
                );
                let want = contacts_of(&brute, p, R, None, 0.0);
                touching += usize::from(!want.is_empty());
                for w in &walls {
                    assert_eq!(contacts_of(w, p, R, None, 0.0), want, "at {p}, grid {}", w.mesh.cell_size());
                }
            }
        }
    }
    assert!(touching > 1000, "{touching}");
}

#[test]
fn convex_edges_and_corners_count_once_and_concave_corners_twice() {
    let (lo, hi) = (DVec3::new(-0.05, -0.05, -0.05), DVec3::new(0.05, 0.05, 0.05));
    let cube = MeshWall::fixed(TriMesh::from_triangles(&box_triangles(lo, hi)).unwrap());
    let d = R - 1e-5;
    // Over the edge x = y = 0.05 (the diagonal of the quad faces meets it at a corner): rounded.
    for z in [0.0, 0.031, -0.049] {
        let p = DVec3::new(0.05, 0.05, z) + DVec3::new(1.0, 1.0, 0.0).normalize() * d;
        let c = contacts_of(&cube, p, R, None, 0.0);
        assert_eq!(c.len(), 1, "edge at z = {z}: {:?}", c.as_slice());
        assert!((c.as_slice()[0].normal - DVec3::new(1.0, 1.0, 0.0).normalize()).length() < 1e-9);
        assert!((c.as_slice()[0].overlap_m - 1e-5).abs() < 1e-12);
    }
    // Over a corner.
    let p = hi + DVec3::ONE.normalize() * d;
    let c = contacts_of(&cube, p, R, None, 0.0);
    assert_eq!(c.len(), 1);
    assert!((c.as_slice()[0].normal - DVec3::ONE.normalize()).length() < 1e-9);
    // Next to the edge on the top face: the face alone.
    let c = contacts_of(&cube, DVec3::new(0.049, 0.01, 0.05 + d), R, None, 0.0);
    assert_eq!(c.len(), 1);
    assert!((c.as_slice()[0].normal - DVec3::Z).length() < 1e-12);
    // Inside a concave corner (floor and wall): one contact each, two patches, two ids.
    let v = vec![
        DVec3::new(0.0, -0.1, 0.0),
        DVec3::new(0.1, -0.1, 0.0),
        DVec3::new(0.1, 0.1, 0.0),
        DVec3::new(0.0, 0.1, 0.0),
        DVec3::new(0.0, -0.1, 0.1),
        DVec3::new(0.0, 0.1, 0.1),
    ];
    let corner = MeshWall::fixed(TriMesh::new(v, vec![[0, 1, 2], [0, 2, 3], [0, 3, 5], [0, 5, 4]]).unwrap());
    let c = contacts_of(&corner, DVec3::new(d, 0.02, d), R, None, 0.0);
    assert_eq!(c.len(), 2, "{:?}", c.as_slice());
    assert_ne!(c.as_slice()[0].wall_id, c.as_slice()[1].wall_id);
    let normals: Vec<DVec3> = c.iter().map(|c| c.normal).collect();
    assert!(normals.iter().any(|n| (*n - DVec3::Z).length() < 1e-12));
    assert!(normals.iter().any(|n| (*n - DVec3::X).length() < 1e-12));
}
