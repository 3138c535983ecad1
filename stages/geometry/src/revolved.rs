//! Solids of revolution: a closed profile in the (x, r) half-plane turned
//! about the x axis, meshed as a closed, outward-wound triangle mesh (the
//! turned parts of the catalog generator, the curved-mesh tests and benches).

use nalgebra::Point3;

use crate::stl::TriangleMesh;

/// The closed solid swept by the closed profile `(x, r)` (every r > 0) turned about the x axis in
/// `segments` steps (angle from +z towards +y), wound counter-clockwise seen from outside.
pub fn revolve(profile: &[[f64; 2]], segments: usize) -> TriangleMesh {
    let (n, m) = (profile.len(), segments);
    let vertices: Vec<Point3<f64>> = (0..m)
        .flat_map(|j| {
            let (s, c) = (std::f64::consts::TAU * j as f64 / m as f64).sin_cos();
            profile.iter().map(move |p| Point3::new(p[0], p[1] * s, p[1] * c))
        })
        .collect();
    let id = |i: usize, j: usize| ((j % m) * n + i % n) as u32;
    let mut triangles = Vec::with_capacity(2 * n * m);
    for j in 0..m {
        for i in 0..n {
            let q = [id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)];
            triangles.push([q[0], q[1], q[2]]);
            triangles.push([q[0], q[2], q[3]]);
        }
    }
    let mut mesh = TriangleMesh { vertices, triangles };
    if mesh.signed_volume() < 0.0 {
        for t in &mut mesh.triangles {
            t.swap(1, 2);
        }
    }
    mesh
}

/// The rectangle `x0..x1` by `r0..r1` with each corner replaced by a quarter arc of radius `rho` in
/// `steps` chords, clockwise in `(x, r)` from the inner front corner: a ring's profile for [`revolve`].
pub fn rounded_rectangle(x: [f64; 2], r: [f64; 2], rho: f64, steps: usize) -> Vec<[f64; 2]> {
    use std::f64::consts::FRAC_PI_2;
    let corners = [
        (x[0], r[0], 1.0, 1.0),
        (x[0], r[1], 1.0, -1.0),
        (x[1], r[1], -1.0, -1.0),
        (x[1], r[0], -1.0, 1.0),
    ];
    corners
        .into_iter()
        .enumerate()
        .flat_map(|(k, (cx, cr, sx, sr))| {
            (0..=steps).map(move |j| {
                // Clockwise: each corner's arc turns a quarter from where the previous one ended.
                let t = FRAC_PI_2 * (3.0 - k as f64 - j as f64 / steps as f64);
                [cx + sx * rho + rho * t.cos(), cr + sr * rho + rho * t.sin()]
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A rounded ring turned finely encloses close to its analytic volume, wound outward and closed.
    #[test]
    fn rounded_ring_is_a_closed_outward_solid_of_its_volume() {
        let (x, r, rho) = ([-0.03, 0.03], [0.025, 0.06], 0.008);
        let mesh = revolve(&rounded_rectangle(x, r, rho, 24), 720);
        let volume = mesh.signed_volume();
        // Pappus: the profile's area times the path of its centroid; the profile is symmetric in r
        // about the middle radius, so its centroid lies there.
        let area = (x[1] - x[0]) * (r[1] - r[0]) - (4.0 - std::f64::consts::PI) * rho * rho;
        let expected = area * std::f64::consts::TAU * 0.5 * (r[0] + r[1]);
        assert!((volume - expected).abs() < 1e-3 * expected, "{volume} vs {expected}");
        let exact = crate::exact::ExactMesh::new(mesh.vertices, mesh.triangles).unwrap();
        assert!(exact.is_oriented());
    }
}
