//! The exact phase (capsule hit confirmed or cleared by the link's convex
//! hulls) never clears a configuration whose link meshes intersect an
//! obstacle: the shipped Viper s650 (hulls from its URDF meshes, stored in
//! the model file) against parry on the raw URDF meshes, over random
//! configurations and boxes; and it clears some capsule hits (else it would
//! be no phase at all). Also: the shipped models' hulls belong to their link capsules.

use std::path::PathBuf;

use nalgebra::{Point3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use spindle_geometry::collision::{check_with, hull_inside, CollisionParams};
use spindle_geometry::exact::{intersects, Placed};
use spindle_geometry::urdf::{load, UrdfOptions};
use spindle_geometry::{fk, Obb, Obstacle, RobotModel, Scene, SHIPPED_MODELS};

fn robots_dir() -> Option<PathBuf> {
    spindle_test_support::shared_dataset("robots")
}

#[test]
fn shipped_hulls_belong_to_their_link_capsules() {
    for name in SHIPPED_MODELS {
        let m = RobotModel::shipped(name).unwrap();
        assert!(m.hulls().len() >= 6, "{name}: {} hulls", m.hulls().len());
        for h in m.hulls() {
            let inside = m
                .capsules()
                .iter()
                .any(|c| c.link == h.link && hull_inside(&h.hull, &c.capsule));
            assert!(inside, "{name}: hull of link {} outside its capsules", h.link.0);
        }
    }
}

#[test]
fn exact_phase_never_clears_intersecting_meshes() {
    let Some(dir) = robots_dir() else { return };
    let root = dir.join("adept_viper_s650");
    let xml = std::fs::read_to_string(root.join("viper_s650.urdf")).unwrap();
    let resolver = |name: &str| std::fs::read(root.join(name)).map_err(|e| e.to_string());
    let urdf = load(&xml, "viper_s650.urdf", &resolver, &UrdfOptions::default()).unwrap();
    let shipped = RobotModel::shipped("viper_s650").unwrap();
    // Links only: the shipped model's tool head has no URDF mesh to compare with.
    let flange = shipped.flange();
    let links_only: Vec<_> = shipped
        .capsules()
        .iter()
        .filter(|c| c.link != flange || c.capsule.a.z.max(c.capsule.b.z) <= 1e-6)
        .copied()
        .collect();
    let model = shipped.with_capsules(links_only).unwrap();
    let params = CollisionParams {
        self_collision: false,
        refine_meshes: true,
        margin_m: 0.0,
    };
    let capsules_only = CollisionParams {
        refine_meshes: false,
        ..params.clone()
    };
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let (mut meshes_hit, mut cleared, mut capsule_hits) = (0, 0, 0);
    for _ in 0..600 {
        let q: Vec<f64> = model
            .joints()
            .iter()
            .map(|j| rng.random_range(j.limits[0].max(-2.5)..j.limits[1].min(2.5)))
            .collect();
        let centre = Point3::new(
            rng.random_range(-0.2..0.6),
            rng.random_range(-0.4..0.4),
            rng.random_range(0.0..0.7),
        );
        let half = Vector3::new(
            rng.random_range(0.01..0.08),
            rng.random_range(0.01..0.08),
            rng.random_range(0.01..0.08),
        );
        let rot = UnitQuaternion::from_scaled_axis(Vector3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        ));
        let obb = Obb::new(centre, half, rot).unwrap();
        let mut scene = Scene::new();
        scene.push(Obstacle::Box(obb));
        let f = fk::fk(&urdf.model, &q).unwrap();
        // The moving links' raw meshes (the base never moves).
        let raw = urdf
            .model
            .meshes()
            .iter()
            .filter(|m| m.link.0 != 0)
            .any(|m| intersects(Placed::Mesh(&m.mesh, &f.world_from_link[m.link.0]), Placed::Obb(&obb)));
        let exact = !check_with(&model, &scene, &q, &params).unwrap().is_free();
        let capsule = !check_with(&model, &scene, &q, &capsules_only).unwrap().is_free();
        if raw {
            meshes_hit += 1;
            assert!(
                exact,
                "the exact phase cleared q {q:?} against {obb:?}, whose link meshes intersect"
            );
        }
        capsule_hits += capsule as usize;
        cleared += (capsule && !exact) as usize;
    }
    println!("{meshes_hit} mesh contacts, {capsule_hits} capsule hits, {cleared} cleared by the exact phase");
    assert!(meshes_hit > 20 && cleared > 5);
}
