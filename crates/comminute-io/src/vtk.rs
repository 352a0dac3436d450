//! VTK XML UnstructuredGrid (`.vtu`) files for ParaView / VisIt: DEM particles and mill geometry.
//!
//! A small hand-written writer, ASCII only (`format="ascii"`): larger than binary or appended
//! data, but simple, diffable and readable by every VTK version since 5. The documents follow
//! the VTK XML file format, `version="1.0"` with `header_type="UInt64"`:
//!
//! * points as `Float64` triples in `<Points>`;
//! * cells as `Int64` `connectivity` and `offsets` (the end of each cell in `connectivity`) and
//!   `UInt8` `types` ([`VTK_VERTEX`] = 1 for particles, [`VTK_TRIANGLE`] = 5 for surfaces);
//! * floating-point values in Rust's shortest round-trip scientific form (`1.25e-2`), so nothing
//!   is lost in the text. Non-finite values come out as `NaN`, `inf` and `-inf`, which VTK's
//!   ASCII parser rejects: check the state before writing it.
//!
//! The functions that build a document return its text and do no I/O; [`write_vtu`] writes one
//! atomically (see [`crate::atomic::write_atomic`]).
//!
//! ```
//! use comminute_io::vtk::{particles_vtu, triangles_vtu};
//! let text = particles_vtu(&[[0.0, 0.1, 0.0]], &[0.0125], &[[1.0, 0.0, 0.0]], &[0]);
//! assert!(text.contains(r#"<Piece NumberOfPoints="1" NumberOfCells="1">"#));
//! let tri = triangles_vtu(&[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], &[[0, 1, 2]]);
//! assert!(tri.contains(r#"Name="types""#));
//! ```

use std::fmt::Write as _;
use std::path::Path;

use crate::atomic::write_atomic;
use crate::error::IoError;

/// VTK cell type of a single point (`VTK_VERTEX`).
pub const VTK_VERTEX: u8 = 1;
/// VTK cell type of a linear triangle (`VTK_TRIANGLE`).
pub const VTK_TRIANGLE: u8 = 5;

/// Values per line in the ASCII arrays of scalars (vectors are written one per line).
const PER_LINE: usize = 6;

/// A VTU document of particles: one `VTK_VERTEX` cell per particle, with point data `radius`
/// (m), `velocity` (m/s, three components) and `material` (an index, `UInt32`). Positions in m.
///
/// # Panics
/// If `radius`, `velocity` or `material` does not have one entry per position.
pub fn particles_vtu(positions: &[[f64; 3]], radius: &[f64], velocity: &[[f64; 3]], material: &[u32]) -> String {
    particles_vtu_with(positions, radius, velocity, material, &[])
}

/// [`particles_vtu`] with further `Float64` point-data scalars, `(name, values)`, e.g.
/// `("diameter_mm", ...)` and `("damage", ...)` to colour ore particles by size and damage.
///
/// # Panics
/// If an array does not have one entry per position.
pub fn particles_vtu_with(
    positions: &[[f64; 3]],
    radius: &[f64],
    velocity: &[[f64; 3]],
    material: &[u32],
    extra: &[(&str, &[f64])],
) -> String {
    let n = positions.len();
    assert_eq!(radius.len(), n, "particles_vtu: {} radii for {n} positions", radius.len());
    assert_eq!(velocity.len(), n, "particles_vtu: {} velocities for {n} positions", velocity.len());
    assert_eq!(material.len(), n, "particles_vtu: {} materials for {n} positions", material.len());
    for (name, values) in extra {
        assert_eq!(values.len(), n, "particles_vtu: {} values of {name} for {n} positions", values.len());
    }

    let mut s = String::new();
    header(&mut s, n, n);
    s.push_str("      <PointData Scalars=\"radius\" Vectors=\"velocity\">\n");
    scalar_array(&mut s, "Float64", "radius", radius.iter().map(|&r| fmt_f64(r)));
    vector_array(&mut s, Some("velocity"), velocity);
    scalar_array(&mut s, "UInt32", "material", material.iter().map(|m| m.to_string()));
    for (name, values) in extra {
        scalar_array(&mut s, "Float64", name, values.iter().map(|&v| fmt_f64(v)));
    }
    s.push_str("      </PointData>\n");
    points(&mut s, positions);
    let cells: Vec<Vec<u64>> = (0..n as u64).map(|i| vec![i]).collect();
    cells_block(&mut s, &cells, VTK_VERTEX);
    footer(&mut s);
    s
}

/// A VTU document of a triangulated surface (the mill shell, lifters and end plates as the
/// caller tessellates them): one `VTK_TRIANGLE` cell per triangle, indices into `vertices`
/// (m), no point or cell data.
///
/// # Panics
/// If a triangle refers to a vertex that does not exist.
pub fn triangles_vtu(vertices: &[[f64; 3]], triangles: &[[u32; 3]]) -> String {
    let nv = vertices.len();
    for (k, t) in triangles.iter().enumerate() {
        for &v in t {
            assert!((v as usize) < nv, "triangles_vtu: triangle {k} refers to vertex {v}, but there are {nv} vertices");
        }
    }
    let mut s = String::new();
    header(&mut s, nv, triangles.len());
    points(&mut s, vertices);
    let cells: Vec<Vec<u64>> = triangles.iter().map(|t| t.iter().map(|&v| u64::from(v)).collect()).collect();
    cells_block(&mut s, &cells, VTK_TRIANGLE);
    footer(&mut s);
    s
}

/// Writes a VTU document (from [`particles_vtu`] or [`triangles_vtu`]) to `path` atomically.
pub fn write_vtu(path: &Path, text: &str) -> Result<(), IoError> {
    write_atomic(path, text.as_bytes())
}

/// Shortest round-trip scientific notation (`{:e}`), never a 300-digit decimal.
fn fmt_f64(x: f64) -> String {
    format!("{x:e}")
}

fn header(s: &mut String, points: usize, cells: usize) {
    s.push_str("<?xml version=\"1.0\"?>\n");
    s.push_str(
        "<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n",
    );
    s.push_str("  <UnstructuredGrid>\n");
    let _ = writeln!(s, "    <Piece NumberOfPoints=\"{points}\" NumberOfCells=\"{cells}\">");
}

fn footer(s: &mut String) {
    s.push_str("    </Piece>\n");
    s.push_str("  </UnstructuredGrid>\n");
    s.push_str("</VTKFile>\n");
}

fn points(s: &mut String, p: &[[f64; 3]]) {
    s.push_str("      <Points>\n");
    vector_array(s, None, p);
    s.push_str("      </Points>\n");
}

/// A `Float64` array of three components, one tuple per line.
fn vector_array(s: &mut String, name: Option<&str>, v: &[[f64; 3]]) {
    s.push_str("        <DataArray type=\"Float64\"");
    if let Some(name) = name {
        let _ = write!(s, " Name=\"{name}\"");
    }
    s.push_str(" NumberOfComponents=\"3\" format=\"ascii\">\n");
    for x in v {
        let _ = writeln!(s, "          {} {} {}", fmt_f64(x[0]), fmt_f64(x[1]), fmt_f64(x[2]));
    }
    s.push_str("        </DataArray>\n");
}

/// A one-component array, [`PER_LINE`] values a line.
fn scalar_array(s: &mut String, ty: &str, name: &str, values: impl Iterator<Item = String>) {
    let _ = writeln!(s, "        <DataArray type=\"{ty}\" Name=\"{name}\" format=\"ascii\">");
    let mut on_line = 0;
    for v in values {
        if on_line == 0 {
            s.push_str("          ");
        } else {
            s.push(' ');
        }
        s.push_str(&v);
        on_line += 1;
        if on_line == PER_LINE {
            s.push('\n');
            on_line = 0;
        }
    }
    if on_line != 0 {
        s.push('\n');
    }
    s.push_str("        </DataArray>\n");
}

/// `<Cells>`: connectivity, offsets (cumulative end of each cell) and types, all of one type.
fn cells_block(s: &mut String, cells: &[Vec<u64>], cell_type: u8) {
    s.push_str("      <Cells>\n");
    scalar_array(s, "Int64", "connectivity", cells.iter().flatten().map(|i| i.to_string()));
    let mut end = 0usize;
    let offsets = cells.iter().map(|c| {
        end += c.len();
        end.to_string()
    });
    scalar_array(s, "Int64", "offsets", offsets);
    scalar_array(s, "UInt8", "types", cells.iter().map(|_| cell_type.to_string()));
    s.push_str("      </Cells>\n");
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The attribute `name` of the first element whose tag starts with `tag`.
    fn attr(text: &str, tag: &str, name: &str) -> String {
        let start = text.find(tag).unwrap_or_else(|| panic!("no {tag}"));
        let end = start + text[start..].find('>').unwrap();
        let el = &text[start..end];
        let key = format!(" {name}=\"");
        let a = el.find(&key).unwrap_or_else(|| panic!("no {name} in {el}")) + key.len();
        el[a..a + el[a..].find('"').unwrap()].to_string()
    }

    /// (attributes text, whitespace-separated values) of every `<DataArray>`, in order.
    fn arrays(text: &str) -> Vec<(String, Vec<String>)> {
        let mut out = Vec::new();
        let mut rest = text;
        while let Some(i) = rest.find("<DataArray") {
            let open_end = i + rest[i..].find('>').unwrap();
            let attrs = rest[i..open_end].to_string();
            let close = open_end + rest[open_end..].find("</DataArray>").unwrap();
            let body = &rest[open_end + 1..close];
            assert!(!body.contains('<'), "nested element in a DataArray: {body}");
            out.push((attrs, body.split_whitespace().map(str::to_string).collect()));
            rest = &rest[close + "</DataArray>".len()..];
        }
        out
    }

    fn named<'a>(arrs: &'a [(String, Vec<String>)], name: &str) -> &'a [String] {
        let key = format!("Name=\"{name}\"");
        &arrs.iter().find(|(a, _)| a.contains(&key)).unwrap_or_else(|| panic!("no array {name}")).1
    }

    fn nums<T: std::str::FromStr>(v: &[String]) -> Vec<T>
    where
        T::Err: std::fmt::Debug,
    {
        v.iter().map(|x| x.parse().unwrap()).collect()
    }

    /// Each opening tag has its closing tag, properly nested (a tiny well-formedness check).
    fn check_nesting(text: &str) {
        assert!(text.starts_with("<?xml version=\"1.0\"?>\n"));
        let mut stack: Vec<String> = Vec::new();
        let mut rest = &text[text.find("?>").unwrap() + 2..];
        while let Some(i) = rest.find('<') {
            let j = i + rest[i..].find('>').unwrap();
            let tag = &rest[i + 1..j];
            if let Some(name) = tag.strip_prefix('/') {
                assert_eq!(stack.pop().as_deref(), Some(name), "mismatched </{name}>");
            } else if !tag.ends_with('/') {
                stack.push(tag.split_whitespace().next().unwrap().to_string());
            }
            assert_eq!(tag.matches('"').count() % 2, 0, "unbalanced quotes in <{tag}>");
            rest = &rest[j + 1..];
        }
        assert!(stack.is_empty(), "unclosed: {stack:?}");
    }

    #[test]
    fn particles_document() {
        let n = 13; // more than PER_LINE, so scalar arrays wrap
        let pos: Vec<[f64; 3]> = (0..n).map(|i| [i as f64 * 0.01, -0.5e-300, 1e20]).collect();
        let rad: Vec<f64> = (0..n).map(|i| 0.0125 + i as f64 * 1e-4).collect();
        let vel: Vec<[f64; 3]> = (0..n).map(|i| [1.0, -(i as f64), 1.0 / 3.0]).collect();
        let mat: Vec<u32> = (0..n as u32).map(|i| i % 3).collect();
        let text = particles_vtu(&pos, &rad, &vel, &mat);
        check_nesting(&text);
        assert_eq!(attr(&text, "<VTKFile", "type"), "UnstructuredGrid");
        assert_eq!(attr(&text, "<Piece", "NumberOfPoints"), n.to_string());
        assert_eq!(attr(&text, "<Piece", "NumberOfCells"), n.to_string());

        let arrs = arrays(&text);
        assert_eq!(arrs.len(), 7); // radius, velocity, material, points, connectivity, offsets, types
        let r: Vec<f64> = nums(named(&arrs, "radius"));
        assert_eq!(r, rad); // exact round trip
        let v: Vec<f64> = nums(named(&arrs, "velocity"));
        assert_eq!(v.len(), 3 * n);
        assert_eq!(v, vel.iter().flatten().copied().collect::<Vec<_>>());
        assert!(arrs.iter().any(|(a, _)| a.contains("Name=\"velocity\"") && a.contains("NumberOfComponents=\"3\"")));
        let m: Vec<u32> = nums(named(&arrs, "material"));
        assert_eq!(m, mat);
        let p = &arrs[3];
        assert!(p.0.contains("NumberOfComponents=\"3\"") && !p.0.contains("Name="));
        let pv: Vec<f64> = nums(&p.1);
        assert_eq!(pv, pos.iter().flatten().copied().collect::<Vec<_>>());
        assert!(text.contains(" -5e-301 1e20\n"), "floats must be written in scientific form");

        let conn: Vec<u64> = nums(named(&arrs, "connectivity"));
        assert_eq!(conn, (0..n as u64).collect::<Vec<_>>());
        let off: Vec<u64> = nums(named(&arrs, "offsets"));
        assert_eq!(off, (1..=n as u64).collect::<Vec<_>>());
        let ty: Vec<u8> = nums(named(&arrs, "types"));
        assert_eq!(ty, vec![1u8; n]);
        assert!(text.contains("<PointData Scalars=\"radius\" Vectors=\"velocity\">"));
    }

    #[test]
    fn extra_point_data_round_trips() {
        let pos = [[0.0, 0.0, 0.0], [0.01, 0.0, 0.0]];
        let d = [20.0, 3.5];
        let damage = [0.0, 0.25];
        let text = particles_vtu_with(
            &pos,
            &[0.01, 0.00175],
            &[[0.0; 3]; 2],
            &[1, 1],
            &[("diameter_mm", &d), ("damage", &damage)],
        );
        check_nesting(&text);
        let arrs = arrays(&text);
        assert_eq!(nums::<f64>(named(&arrs, "diameter_mm")), d);
        assert_eq!(nums::<f64>(named(&arrs, "damage")), damage);
    }

    #[test]
    fn empty_particles() {
        let text = particles_vtu(&[], &[], &[], &[]);
        check_nesting(&text);
        assert_eq!(attr(&text, "<Piece", "NumberOfPoints"), "0");
        assert!(arrays(&text).iter().all(|(_, v)| v.is_empty()));
    }

    #[test]
    #[should_panic(expected = "radii")]
    fn particles_length_mismatch_panics() {
        let _ = particles_vtu(&[[0.0; 3]; 2], &[0.01], &[[0.0; 3]; 2], &[0, 0]);
    }

    #[test]
    fn triangles_document() {
        // A unit square as two triangles plus a third on a separate vertex set.
        let verts = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0], [0.5, 0.5, 1.0]];
        let tris = [[0, 1, 2], [0, 2, 3], [1, 2, 4]];
        let text = triangles_vtu(&verts, &tris);
        check_nesting(&text);
        assert_eq!(attr(&text, "<Piece", "NumberOfPoints"), "5");
        assert_eq!(attr(&text, "<Piece", "NumberOfCells"), "3");
        assert!(!text.contains("<PointData"));
        let arrs = arrays(&text);
        assert_eq!(arrs.len(), 4);
        let pv: Vec<f64> = nums(&arrs[0].1);
        assert_eq!(pv.len(), 15);
        assert_eq!(pv[12..], [0.5, 0.5, 1.0]);
        let conn: Vec<u32> = nums(named(&arrs, "connectivity"));
        assert_eq!(conn, tris.iter().flatten().copied().collect::<Vec<_>>());
        let off: Vec<u64> = nums(named(&arrs, "offsets"));
        assert_eq!(off, vec![3, 6, 9]);
        let ty: Vec<u8> = nums(named(&arrs, "types"));
        assert_eq!(ty, vec![5, 5, 5]);
    }

    #[test]
    #[should_panic(expected = "refers to vertex 3")]
    fn triangle_index_out_of_range_panics() {
        let _ = triangles_vtu(&[[0.0; 3]; 3], &[[0, 1, 3]]);
    }

    #[test]
    fn writes_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("balls.vtu");
        let text = particles_vtu(&[[0.0, 0.0, 0.0]], &[0.01], &[[0.0, 0.0, 0.0]], &[7]);
        write_vtu(&p, &text).unwrap();
        assert_eq!(std::fs::read_to_string(&p).unwrap(), text);
        let err = write_vtu(&dir.path().join("missing/x.vtu"), &text).unwrap_err();
        assert!(err.to_string().contains("missing"), "{err}");
    }
}
