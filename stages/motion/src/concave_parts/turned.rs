//! Turned (revolved) part variants (pure, seeded): a spool lying on a
//! pedestal fixture, its axis along x (pointing at the robot), two flanges
//! around a wide groove, a through bore, two full-round ring grooves in each
//! flange's rim and every edge filleted, tessellated the way a CAD export
//! is: each arc of the profile and the revolution itself split at a chordal
//! tolerance (the largest distance of a chord from its arc). Almost every
//! triangle lies on a curved surface (fillets are tori, rims and bore
//! cylinders), and the quads of a revolved grid are planar only one at a
//! time, so coplanar merging does not reduce it. The bore carries two
//! circlip grooves. Nineteen tasks: on the
//! groove floor, on the fillet tangents of the floor's inner edges, on the
//! flanges' inner faces and rim edges, and on outer faces; tool z into the
//! surface (along the fillet's normal at its middle), the tip 0.5 mm outside.

use crate::catalog::{Task, TaskId};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use spindle_geometry::revolved::revolve;

use super::{part_on_pedestal, ConcaveVariant, Mount};

/// Placement and tessellation of the turned variants (defaults: a Viper s650 cell).
#[derive(Debug, Clone, PartialEq)]
pub struct TurnedParams {
    /// Robot, position, table and pedestal (the flanges rest on it).
    pub mount: Mount,
    /// Chordal tolerance, mm (0.05 mm: about 25k triangles).
    pub chord_tol_mm: f64,
}

impl Default for TurnedParams {
    fn default() -> Self {
        Self {
            mount: Mount::default(),
            chord_tol_mm: 0.05,
        }
    }
}

/// Segments an arc of `radius` and `angle` (rad) needs so no chord is farther than `tol` from it.
pub fn arc_segments(radius: f64, angle: f64, tol: f64) -> usize {
    let step = 2.0 * (1.0 - (tol / radius).min(1.0)).acos();
    (angle.abs() / step.max(1e-6)).ceil().max(1.0) as usize
}

/// The closed polygon `corners` ((x, r) and a fillet radius, 0 for a sharp corner) with every corner
/// rounded by the arc tangent to its two edges, each arc split at the chordal tolerance `tol`. A radius
/// must fit its edges (the tangent points of two fillets on one edge may meet, not cross).
pub fn filleted(corners: &[([f64; 2], f64)], tol: f64) -> Vec<[f64; 2]> {
    let n = corners.len();
    let mut out: Vec<[f64; 2]> = Vec::new();
    let sub = |a: [f64; 2], b: [f64; 2]| [a[0] - b[0], a[1] - b[1]];
    let unit = |v: [f64; 2]| {
        let l = v[0].hypot(v[1]);
        [v[0] / l, v[1] / l]
    };
    for i in 0..n {
        let (p, rho) = corners[i];
        if rho <= 0.0 {
            out.push(p);
            continue;
        }
        let u = unit(sub(corners[(i + n - 1) % n].0, p));
        let w = unit(sub(corners[(i + 1) % n].0, p));
        let half = 0.5 * (u[0] * w[0] + u[1] * w[1]).clamp(-1.0, 1.0).acos();
        let t = rho / half.tan();
        let bis = unit([u[0] + w[0], u[1] + w[1]]);
        let c = [p[0] + bis[0] * rho / half.sin(), p[1] + bis[1] * rho / half.sin()];
        let a0 = sub([p[0] + u[0] * t, p[1] + u[1] * t], c);
        let b0 = sub([p[0] + w[0] * t, p[1] + w[1] * t], c);
        // Signed turn from the first tangent point to the second (less than a half turn).
        let sweep = (a0[0] * b0[1] - a0[1] * b0[0]).atan2(a0[0] * b0[0] + a0[1] * b0[1]);
        let k = arc_segments(rho, sweep, tol);
        for s in 0..=k {
            let (sn, cs) = (sweep * s as f64 / k as f64).sin_cos();
            out.push([c[0] + a0[0] * cs - a0[1] * sn, c[1] + a0[0] * sn + a0[1] * cs]);
        }
    }
    // Two fillets whose tangent points meet leave a repeated point.
    out.dedup_by(|a, b| (a[0] - b[0]).hypot(a[1] - b[1]) < 1e-9);
    if out.len() > 1 && (out[0][0] - out[out.len() - 1][0]).hypot(out[0][1] - out[out.len() - 1][1]) < 1e-9 {
        out.pop();
    }
    out
}

/// Variant `index` of the turned family drawn from `seed`.
pub fn turned_variant(index: usize, params: &TurnedParams, seed: u64) -> ConcaveVariant {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ (index as u64).wrapping_mul(0xD1B5_4A32_D192_ED03));
    let mut draw = |lo: f64, hi: f64| rng.random_range(lo..=hi).round();
    // The groove is as wide and as deep as the casting's channel, so a wrist fits along it at floor height.
    let length = draw(200.0, 230.0);
    let flange = draw(34.0, 40.0);
    let rim = draw(58.0, 64.0);
    let floor = rim - draw(20.0, 25.0);
    let bore = draw(18.0, 22.0);
    let inner_fillet = draw(16.0, 18.0);
    let (rim_fillet, outer_fillet, bore_fillet) = (3.0, 2.0, 1.5);
    // Full-round ring grooves in each rim and in the bore: radius, depth, edge fillet.
    let (ring, ring_depth, ring_edge) = (2.5, 4.0, 0.8);
    let tol = params.chord_tol_mm;
    // The profile, clockwise in (x, r): up the front face, along flange A's rim (two ring grooves), down
    // into the groove, along its floor, up flange B, down the back face, back along the bore.
    let mut corners: Vec<([f64; 2], f64)> = vec![([0.0, bore], bore_fillet), ([0.0, rim], outer_fillet)];
    let ring_at = |x0: f64, corners: &mut Vec<([f64; 2], f64)>| {
        corners.push(([x0 - ring, rim], ring_edge));
        corners.push(([x0 - ring, rim - ring_depth], ring));
        corners.push(([x0 + ring, rim - ring_depth], ring));
        corners.push(([x0 + ring, rim], ring_edge));
    };
    for f in [0.3, 0.7] {
        ring_at((f * flange).round(), &mut corners);
    }
    corners.push(([flange, rim], rim_fillet));
    corners.push(([flange, floor], inner_fillet));
    corners.push(([length - flange, floor], inner_fillet));
    corners.push(([length - flange, rim], rim_fillet));
    for f in [0.3, 0.7] {
        ring_at(length - flange + (f * flange).round(), &mut corners);
    }
    corners.push(([length, rim], outer_fillet));
    corners.push(([length, bore], bore_fillet));
    // Two circlip grooves in the bore, walked from the back.
    for f in [0.75, 0.25] {
        let x0 = (f * length).round();
        corners.push(([x0 + ring, bore], ring_edge));
        corners.push(([x0 + ring, bore + ring_depth], ring));
        corners.push(([x0 - ring, bore + ring_depth], ring));
        corners.push(([x0 - ring, bore], ring_edge));
    }
    let profile = filleted(&corners, tol);
    let segments = arc_segments(rim, std::f64::consts::TAU, tol).div_ceil(8) * 8;
    let origin = [
        params.mount.centre_mm[0] - length / 2.0,
        params.mount.centre_mm[1],
        params.mount.table_z_mm + params.mount.pedestal_mm + rim,
    ];
    let mut mesh_mm = revolve(&profile, segments);
    for v in &mut mesh_mm.vertices {
        for k in 0..3 {
            v[k] += origin[k];
        }
    }
    let s = std::f64::consts::FRAC_1_SQRT_2;
    // (cluster, profile point (x, r), profile normal (x, r), angle about the axis from +z, degrees).
    let mut spots: Vec<(&str, [f64; 2], [f64; 2], f64)> = Vec::new();
    let groove = length - 2.0 * flange;
    for (fx, phi) in [(0.2, 0.0), (0.5, 0.0), (0.8, -25.0), (0.5, 25.0)] {
        spots.push(("floor", [flange + fx * groove, floor], [0.0, 1.0], phi));
    }
    // Middle of each floor fillet: the corner moved along the bisector by rho (1 - 1/sqrt 2).
    let d = inner_fillet * (1.0 - s);
    for phi in [0.0, -20.0] {
        spots.push(("inner_edge", [flange + d, floor + d], [s, s], phi));
        spots.push(("inner_edge", [length - flange - d, floor + d], [-s, s], -phi));
    }
    let wall_r = 0.5 * (floor + inner_fillet + rim - rim_fillet);
    for phi in [0.0, -30.0] {
        spots.push(("inner_wall", [flange, wall_r], [1.0, 0.0], phi));
        spots.push(("inner_wall", [length - flange, wall_r], [-1.0, 0.0], -phi));
    }
    let e = rim_fillet * (1.0 - s);
    spots.push(("rim_edge", [flange - e, rim - e], [s, s], 0.0));
    spots.push(("rim_edge", [length - flange + e, rim - e], [-s, s], 0.0));
    let face_r = 0.5 * (bore + rim);
    spots.push(("outer", [0.0, face_r], [-1.0, 0.0], 0.0));
    spots.push(("outer", [0.0, face_r], [-1.0, 0.0], -90.0));
    let o = outer_fillet * (1.0 - s);
    spots.push(("outer", [o, rim - o], [-s, s], 0.0));
    spots.push(("outer", [0.5 * flange, rim], [0.0, 1.0], 0.0));
    spots.push(("outer", [length - 0.5 * flange, rim], [0.0, 1.0], -90.0));
    let mm = |v: f64| (v * 10.0).round() / 10.0;
    let deg = |v: f64| (v.to_degrees() * 10.0).round() / 10.0;
    let tasks = spots
        .iter()
        .enumerate()
        .map(|(i, (cluster, p, n, phi))| {
            let (sp, cp) = phi.to_radians().sin_cos();
            let at = [p[0], p[1] * sp, p[1] * cp];
            let normal = [n[0], n[1] * sp, n[1] * cp];
            // Tool z = -normal: Rx alone for a normal across the axis, else Rz(yaw) Ry(pitch).
            let rpy = if normal[0] == 0.0 {
                [deg(normal[1].atan2(-normal[2])), 0.0, 0.0]
            } else {
                [0.0, deg((-normal[2]).acos()), deg((-normal[1]).atan2(-normal[0]))]
            };
            Task {
                id: TaskId(format!("t{i:02}")),
                position_mm: [0, 1, 2].map(|k| mm(origin[k] + at[k] + 0.5 * normal[k])),
                rpy_deg: Some(rpy),
                rotation: None,
                cluster: Some((*cluster).to_string()),
                path: None,
            }
        })
        .collect();
    let mesh_file = format!("turned{index:03}.stl");
    let part = part_on_pedestal(
        format!("turned{index:03}"),
        "spool",
        &mesh_file,
        &params.mount,
        [0.5 * length - 5.0, 0.5 * rim],
        tasks,
    );
    ConcaveVariant {
        part,
        mesh_mm,
        mesh_file,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashMap;

    #[test]
    fn turned_part_is_a_closed_solid_of_curved_triangles() {
        let v = turned_variant(0, &TurnedParams::default(), 1);
        let m = &v.mesh_mm;
        assert!(
            (20_000..=50_000).contains(&m.triangles.len()),
            "{} triangles",
            m.triangles.len()
        );
        // Closed and consistently wound: every directed edge once, its reverse once.
        let mut edges: HashMap<(u32, u32), u32> = HashMap::new();
        for t in &m.triangles {
            for k in 0..3 {
                *edges.entry((t[k], t[(k + 1) % 3])).or_default() += 1;
            }
        }
        assert!(edges
            .iter()
            .all(|(&(a, b), &n)| n == 1 && edges.get(&(b, a)) == Some(&1)));
        assert!(m.signed_volume() > 0.0);
        // Triangles off the axis-normal planes (not on a front, back or flange face) dominate.
        let curved = m
            .triangles
            .iter()
            .filter(|t| {
                let [a, b, c] = t.map(|k| m.vertices[k as usize]);
                let n = (b - a).cross(&(c - a)).normalize();
                n.x.abs() < 0.999
            })
            .count();
        assert!(curved * 10 > m.triangles.len() * 8, "{curved} curved");
        assert_eq!(v.part.tasks.len(), 19);
    }

    #[test]
    fn chords_stay_within_the_tolerance() {
        let tol = 0.05;
        for r in [0.8, 2.5, 6.0, 60.0] {
            let k = arc_segments(r, std::f64::consts::FRAC_PI_2, tol);
            let half = std::f64::consts::FRAC_PI_4 / k as f64;
            assert!(r * (1.0 - half.cos()) <= tol + 1e-12);
        }
        // A square with one rounded corner keeps its other corners and lies inside the square.
        let p = filleted(
            &[
                ([0.0, 0.0], 0.0),
                ([10.0, 0.0], 2.0),
                ([10.0, 10.0], 0.0),
                ([0.0, 10.0], 0.0),
            ],
            tol,
        );
        assert!(p.contains(&[0.0, 0.0]) && p.contains(&[10.0, 10.0]) && p.len() > 6);
        assert!(p.iter().all(|q| q[0] <= 10.0 + 1e-12 && q[1] >= -1e-12));
        let corner_gap = p
            .iter()
            .map(|q| (q[0] - 10.0).hypot(q[1]))
            .fold(f64::INFINITY, f64::min);
        assert!(
            (corner_gap - 2.0 * (std::f64::consts::SQRT_2 - 1.0)).abs() < 0.06,
            "{corner_gap}"
        );
    }
}
