//! Prints the `[[hulls]]` rows of a shipped DH model: for each link's URDF
//! collision mesh, moved from the URDF link frame into the DH link frame
//! (both models have the same joint values), the convex polytope bounded by
//! the mesh's supporting planes along 96 directions spread over the sphere
//! and the normals of the 96 largest facets of its convex hull (a discrete
//! oriented polytope: it contains the mesh's convex hull, with a few
//! hundred vertices instead of the hull's hundreds to thousands). Vertices in mm,
//! rounded to 0.01 mm (a vertex moves by at most 0.0087 mm, covered by
//! `exact::HULL_ROUNDING_M` in the exact phase). The comment above each row
//! gives the polytope's volume against the mesh hull's.
//!
//! cargo run -p spindle-geometry --release --example fit_hulls -- \
//!     ../shared/datasets/robots/adept_viper_s650 viper_s650.urdf viper_s650

use nalgebra::{Matrix3, Point3, Vector3};
use spindle_geometry::exact::{hull_facets, hull_vertices, ExactConvex};
use spindle_geometry::urdf::{load, UrdfOptions};
use spindle_geometry::{fk, RobotModel};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let [_, dir, file, shipped] = &args[..] else {
        eprintln!("usage: fit_hulls ROBOT_DIR URDF_FILE SHIPPED_NAME");
        std::process::exit(2);
    };
    let root = std::path::Path::new(dir);
    let xml = std::fs::read_to_string(root.join(file)).expect("read URDF");
    let resolver = |name: &str| std::fs::read(root.join(name)).map_err(|e| e.to_string());
    let imp = load(&xml, file, &resolver, &UrdfOptions::default()).expect("import");
    let dh = RobotModel::shipped(shipped).expect("shipped model");
    let q0 = vec![0.0; dh.dof()];
    let fu = fk::fk(&imp.model, &q0).unwrap();
    let fd = fk::fk(&dh, &q0).unwrap();
    for (i, fit) in imp.fits.iter().enumerate() {
        let mesh = imp.model.meshes().iter().find(|m| m.link == fit.body).unwrap();
        let dh_from_urdf = fd.world_from_link[i].inverse() * fu.world_from_link[fit.body.0];
        let moved: Vec<Point3<f64>> = mesh.mesh.vertices().iter().map(|p| dh_from_urdf * p).collect();
        let hull = supporting_polytope(&moved, 96, 96);
        let vol = |p: &[Point3<f64>]| ExactConvex::hull(p).map_or(f64::NAN, |h| h.volume_m3());
        let overshoot = vol(&hull) / vol(&hull_vertices(&moved).expect("hull")) - 1.0;
        let out: Vec<String> = hull
            .iter()
            .map(|p| format!("[{:.2}, {:.2}, {:.2}]", p.x * 1e3, p.y * 1e3, p.z * 1e3))
            .collect();
        println!(
            "# {} ({} triangles): {} vertices, volume {:.1} % over the mesh's convex hull\n[[hulls]]\nlink = {i}\npoints_mm = [{}]\n",
            fit.link,
            fit.triangles,
            hull.len(),
            overshoot * 100.0,
            out.join(", ")
        );
    }
}

/// Vertices of `{x : n_k . x <= max_v n_k . v}` over `uniform` Fibonacci-sphere directions and the
/// normals of the `facets` largest hull facets (each at least 5 degrees from the directions before it).
fn supporting_polytope(points: &[Point3<f64>], uniform: usize, facets: usize) -> Vec<Point3<f64>> {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    let mut dirs: Vec<Vector3<f64>> = (0..uniform)
        .map(|k| {
            let z = 1.0 - 2.0 * (k as f64 + 0.5) / uniform as f64;
            let r = (1.0 - z * z).sqrt();
            let phi = golden * k as f64;
            Vector3::new(r * phi.cos(), r * phi.sin(), z)
        })
        .collect();
    let mut big = hull_facets(points);
    big.sort_by(|a, b| b.1.total_cmp(&a.1));
    let mut added = 0;
    for (normal, _) in big {
        if added == facets {
            break;
        }
        if dirs.iter().all(|d| d.dot(&normal) < 5f64.to_radians().cos()) {
            dirs.push(normal);
            added += 1;
        }
    }
    let n = dirs.len();
    let support: Vec<f64> = dirs
        .iter()
        .map(|d| {
            points
                .iter()
                .map(|p| d.dot(&p.coords))
                .fold(f64::NEG_INFINITY, f64::max)
        })
        .collect();
    let scale = support.iter().fold(0.0f64, |m, h| m.max(h.abs())).max(1e-3);
    let mut out: Vec<Point3<f64>> = Vec::new();
    for i in 0..n {
        for j in i + 1..n {
            for k in j + 1..n {
                let m = Matrix3::from_rows(&[dirs[i].transpose(), dirs[j].transpose(), dirs[k].transpose()]);
                let Some(inv) = m.try_inverse().filter(|_| m.determinant().abs() > 1e-6) else {
                    continue;
                };
                let x = inv * Vector3::new(support[i], support[j], support[k]);
                let feasible = dirs.iter().zip(&support).all(|(d, h)| d.dot(&x) <= h + 1e-9 * scale);
                if feasible && out.iter().all(|p| (p.coords - x).norm() > 1e-7) {
                    out.push(Point3::from(x));
                }
            }
        }
    }
    out
}
