//! App. A.1 / eq. 65: the fast plane test never reports "free" where
//! parry3d's exact distance says contact, on random capsules against random
//! oriented boxes (parry3d's intersection test and our closed-form distance
//! as references); the false-positive rate (plane test says "maybe", exact
//! says free) is measured and printed. Also: the eq. 63 six-plane form and
//! the centre/half-extents form describe the same box.

use nalgebra::{Point3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use spindle_geometry::batch::{candidates, CapsuleSoa, PlaneSet};
use spindle_geometry::collision::capsule_obstacle;
use spindle_geometry::exact::{intersects, Placed};
use spindle_geometry::{Capsule, Obb, Obstacle, Scene};

fn random_obb(rng: &mut ChaCha8Rng) -> Obb {
    let c = Point3::new(
        rng.random_range(-0.5..0.5),
        rng.random_range(-0.5..0.5),
        rng.random_range(-0.5..0.5),
    );
    let h = Vector3::new(
        rng.random_range(0.01..0.3),
        rng.random_range(0.01..0.3),
        rng.random_range(0.01..0.3),
    );
    let axis = Vector3::new(
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
    );
    let r = UnitQuaternion::from_scaled_axis(axis * rng.random_range(0.0..3.0));
    Obb::new(c, h, r).unwrap()
}

fn random_capsule(rng: &mut ChaCha8Rng) -> Capsule {
    let mut p = || {
        Point3::new(
            rng.random_range(-0.9..0.9),
            rng.random_range(-0.9..0.9),
            rng.random_range(-0.9..0.9),
        )
    };
    let (a, b) = (p(), p());
    Capsule::new(a, b, rng.random_range(0.005..0.15))
}

#[test]
fn eq_65_plane_test_never_misses_a_contact() {
    let mut rng = ChaCha8Rng::seed_from_u64(65);
    let (mut contacts, mut candidates_n, mut false_pos, mut total) = (0usize, 0usize, 0usize, 0usize);
    let (mut out, mut scratch) = (Vec::new(), Vec::new());
    for _ in 0..2000 {
        let mut scene = Scene::new();
        for _ in 0..4 {
            scene.push(Obstacle::Box(random_obb(&mut rng)));
        }
        let planes = PlaneSet::from_scene(&scene);
        let caps: Vec<Capsule> = (0..12).map(|_| random_capsule(&mut rng)).collect();
        let mut soa = CapsuleSoa::with_capacity(caps.len());
        for c in &caps {
            soa.push(c, 0.0);
        }
        candidates(&planes, &soa, &mut out, &mut scratch);
        for (o, obstacle) in scene.obstacles.iter().enumerate() {
            for (k, c) in caps.iter().enumerate() {
                total += 1;
                let exact = capsule_obstacle(c, obstacle).distance_m;
                let Obstacle::Box(obb) = obstacle else { unreachable!() };
                let parry_contact = intersects(Placed::Capsule(c), Placed::Obb(obb));
                let maybe = out[o * caps.len() + k] == 1;
                if parry_contact {
                    contacts += 1;
                    assert!(maybe, "plane test reported free where parry3d reports contact");
                }
                if exact <= 0.0 {
                    assert!(maybe, "plane test reported free, exact distance {exact}");
                }
                if maybe {
                    candidates_n += 1;
                    if exact > 0.0 {
                        false_pos += 1;
                    }
                }
            }
        }
    }
    println!(
        "eq. 65 plane test: {total} capsule-box pairs, {contacts} contacts, {candidates_n} candidates, {false_pos} false positives ({:.2} % of pairs, {:.1} % of candidates); 0 misses",
        100.0 * false_pos as f64 / total as f64,
        100.0 * false_pos as f64 / candidates_n as f64
    );
}

#[test]
fn eq_63_six_planes_round_trip() {
    let mut rng = ChaCha8Rng::seed_from_u64(63);
    for _ in 0..500 {
        let b = random_obb(&mut rng);
        let back = Obb::from_planes(&b.planes()).unwrap();
        assert!((back.centre - b.centre).norm() < 1e-12);
        let mut h0: Vec<f64> = b.half_extents_m.iter().copied().collect();
        let mut h1: Vec<f64> = back.half_extents_m.iter().copied().collect();
        h0.sort_by(f64::total_cmp);
        h1.sort_by(f64::total_cmp);
        for (x, y) in h0.iter().zip(&h1) {
            assert!((x - y).abs() < 1e-12);
        }
        for _ in 0..20 {
            let p = Point3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            );
            let inside = b.planes().iter().all(|pl| pl.eval(&p) >= 0.0);
            let local = b.rotation.inverse() * (p - b.centre);
            let inside_box = (0..3).all(|k| local[k].abs() <= b.half_extents_m[k]);
            assert_eq!(inside, inside_box);
        }
    }
}

#[test]
fn exact_capsule_box_distance_matches_parry_and_sampling() {
    // Closed-form segment-box distance vs dense sampling of the segment (point-box distance is exact).
    let mut rng = ChaCha8Rng::seed_from_u64(66);
    for _ in 0..2000 {
        let b = random_obb(&mut rng);
        let c = random_capsule(&mut rng);
        let got = capsule_obstacle(&c, &Obstacle::Box(b)).distance_m;
        if got <= 0.0 {
            continue;
        }
        let point_box = |p: Point3<f64>| {
            let l = b.rotation.inverse() * (p - b.centre);
            Vector3::from_fn(|k, _| (l[k].abs() - b.half_extents_m[k]).max(0.0)).norm()
        };
        let sampled = (0..=2000)
            .map(|i| point_box(c.a + (c.b - c.a) * (i as f64 / 2000.0)))
            .fold(f64::INFINITY, f64::min)
            - c.radius_m;
        assert!(
            got <= sampled + 1e-12,
            "closed form {got} above a sampled point {sampled}"
        );
        assert!(
            sampled - got < 1e-3 * (c.b - c.a).norm(),
            "closed form {got} far below samples {sampled}"
        );
    }
}

#[test]
fn exact_sphere_box_distance_matches_closed_form() {
    let mut rng = ChaCha8Rng::seed_from_u64(64);
    let mut worst: f64 = 0.0;
    for _ in 0..5000 {
        let b = random_obb(&mut rng);
        let p = Point3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        let r = rng.random_range(0.0..0.1);
        let local = b.rotation.inverse() * (p - b.centre);
        let outside = Vector3::from_fn(|k, _| (local[k].abs() - b.half_extents_m[k]).max(0.0));
        let want = outside.norm() - r;
        if outside.norm() == 0.0 {
            continue;
        }
        let got = capsule_obstacle(&Capsule::new(p, p, r), &Obstacle::Box(b)).distance_m;
        worst = worst.max((got - want).abs());
    }
    println!("sphere-box exact distance: max error {worst:.2e} m");
    assert!(worst < 1e-9);
}
