//! STL meshes (binary and ASCII, via stl_io) from bytes: the crate does no
//! file IO, the caller passes the file's contents and its name for errors.
//! Degenerate meshes (an empty file, no triangles, NaN coordinates, zero
//! area) are errors; zero-area triangles are dropped and counted. Whether a
//! mesh is closed (a solid) or open (a surface) is the obstacle's concern
//! ([`crate::exact::ExactMesh`]).

use std::io::Cursor;

use nalgebra::Point3;

use crate::error::MeshError;

/// A triangle mesh: vertices (m) and vertex-index triangles.
#[derive(Debug, Clone, PartialEq)]
pub struct TriangleMesh {
    /// Vertices.
    pub vertices: Vec<Point3<f64>>,
    /// Triangles.
    pub triangles: Vec<[u32; 3]>,
}

impl TriangleMesh {
    /// The enclosed volume (m^3 for a mesh in m), positive when the triangles wind outward (a closed mesh).
    pub fn signed_volume(&self) -> f64 {
        self.triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|k| self.vertices[k as usize].coords);
                a.dot(&b.cross(&c)) / 6.0
            })
            .sum()
    }
}

/// Parses STL bytes and multiplies every coordinate by `scale` (e.g. 0.001 for mm files).
pub fn parse_stl(bytes: &[u8], file: &str, scale: [f64; 3]) -> Result<TriangleMesh, MeshError> {
    parse_stl_counted(bytes, file, scale).map(|(mesh, _)| mesh)
}

/// One line for a mesh that lost zero-area triangles on reading (`None` when it lost none).
pub fn degenerate_warning(file: &str, dropped: usize) -> Option<String> {
    (dropped > 0).then(|| format!("{file}: {dropped} zero-area (degenerate) triangles dropped on reading"))
}

/// [`parse_stl`], also counting the zero-area triangles it dropped (for a warning: a degenerate
/// facet carries no surface, but many of them suggest a broken export).
pub fn parse_stl_counted(bytes: &[u8], file: &str, scale: [f64; 3]) -> Result<(TriangleMesh, usize), MeshError> {
    if bytes.iter().all(u8::is_ascii_whitespace) {
        return Err(MeshError::Degenerate {
            file: file.into(),
            reason: "empty file".into(),
        });
    }
    let mut cursor = Cursor::new(bytes);
    let mesh = stl_io::read_stl(&mut cursor).map_err(|e| MeshError::BadStl {
        file: file.into(),
        message: e.to_string(),
    })?;
    let degenerate = |reason: String| MeshError::Degenerate {
        file: file.into(),
        reason,
    };
    if mesh.faces.is_empty() {
        return Err(degenerate("no triangles".into()));
    }
    let vertices: Vec<Point3<f64>> = mesh
        .vertices
        .iter()
        .map(|v| Point3::new(v[0] as f64 * scale[0], v[1] as f64 * scale[1], v[2] as f64 * scale[2]))
        .collect();
    if let Some(i) = vertices.iter().position(|p| !p.coords.iter().all(|c| c.is_finite())) {
        return Err(degenerate(format!("vertex {i} is not finite")));
    }
    let mut triangles = Vec::with_capacity(mesh.faces.len());
    let mut area = 0.0;
    for (i, f) in mesh.faces.iter().enumerate() {
        if f.vertices.iter().any(|&k| k >= vertices.len()) {
            return Err(degenerate(format!("triangle {i} refers to a missing vertex")));
        }
        let t = [f.vertices[0] as u32, f.vertices[1] as u32, f.vertices[2] as u32];
        let (a, b, c) = (
            vertices[t[0] as usize],
            vertices[t[1] as usize],
            vertices[t[2] as usize],
        );
        let ar = 0.5 * (b - a).cross(&(c - a)).norm();
        if ar > 0.0 {
            area += ar;
            triangles.push(t);
        }
    }
    if area.is_nan() || area <= 0.0 || triangles.is_empty() {
        return Err(degenerate("zero total area".into()));
    }
    let dropped = mesh.faces.len() - triangles.len();
    Ok((TriangleMesh { vertices, triangles }, dropped))
}

/// The mesh as binary STL bytes (via stl_io; coordinates as stored, f32), outward normals from the winding.
pub fn to_binary_stl(mesh: &TriangleMesh) -> Vec<u8> {
    let triangles: Vec<stl_io::Triangle> = mesh
        .triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|k| mesh.vertices[k as usize]);
            let n = (b - a).cross(&(c - a)).try_normalize(0.0).unwrap_or_default();
            let v = |p: Point3<f64>| stl_io::Vertex::new([p.x as f32, p.y as f32, p.z as f32]);
            stl_io::Triangle {
                normal: stl_io::Normal::new([n.x as f32, n.y as f32, n.z as f32]),
                vertices: [v(a), v(b), v(c)],
            }
        })
        .collect();
    let mut out = Vec::with_capacity(84 + 50 * triangles.len());
    stl_io::write_stl(&mut out, triangles.iter()).expect("writing to memory cannot fail");
    out
}
