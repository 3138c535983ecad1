//! Prints the `[[capsules]]` rows of a shipped DH model, fitted to the URDF
//! collision meshes of the same robot and moved from the URDF link frames
//! into the DH link frames (both models have the same joint values).
//!
//! cargo run -p spindle-geometry --release --example fit_capsules -- \
//!     ../shared/datasets/robots/adept_viper_s650 viper_s650.urdf viper_s650 1,2,3,2,2,1,1

use spindle_geometry::capsule::fit_capsule_pieces;
use spindle_geometry::urdf::{load, UrdfOptions};
use spindle_geometry::{fk, RobotModel};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let [_, dir, file, shipped, pieces] = &args[..] else {
        eprintln!("usage: fit_capsules ROBOT_DIR URDF_FILE SHIPPED_NAME PIECES_PER_LINK(comma list)");
        std::process::exit(2);
    };
    let root = std::path::Path::new(dir);
    let xml = std::fs::read_to_string(root.join(file)).expect("read URDF");
    let resolver = |name: &str| std::fs::read(root.join(name)).map_err(|e| e.to_string());
    let imp = load(&xml, file, &resolver, &UrdfOptions::default()).expect("import");
    let dh = RobotModel::shipped(shipped).expect("shipped model");
    let pieces: Vec<usize> = pieces.split(',').map(|p| p.parse().expect("count")).collect();
    let q0 = vec![0.0; dh.dof()];
    let fu = fk::fk(&imp.model, &q0).unwrap();
    let fd = fk::fk(&dh, &q0).unwrap();
    for (i, fit) in imp.fits.iter().enumerate() {
        let mesh = imp.model.meshes().iter().find(|m| m.link == fit.body).unwrap();
        let dh_from_urdf = fd.world_from_link[i].inverse() * fu.world_from_link[fit.body.0];
        let n = pieces.get(i).copied().unwrap_or(1);
        let caps = fit_capsule_pieces(mesh.mesh.vertices(), mesh.mesh.triangles(), n);
        let one = fit.fit;
        println!(
            "# {} ({} triangles): one capsule r = {:.1} mm, volume overshoot {:.0} %; {} piece(s):",
            fit.link,
            fit.triangles,
            one.radius_m * 1e3,
            one.overshoot * 100.0,
            caps.len()
        );
        for c in caps {
            let c = c.transformed(&dh_from_urdf);
            let mm = |p: nalgebra::Point3<f64>| format!("[{:.1}, {:.1}, {:.1}]", p.x * 1e3, p.y * 1e3, p.z * 1e3);
            println!(
                "[[capsules]]\nlink = {i}\na_mm = {}\nb_mm = {}\nradius_mm = {:.1}\n",
                mm(c.a),
                mm(c.b),
                (c.radius_m * 1e3 * 10.0).ceil() / 10.0
            );
        }
    }
}
