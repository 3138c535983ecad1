//! Unit and property tests of the motion laws.

use super::*;
use proptest::prelude::*;

fn limits() -> JointLimits {
    JointLimits {
        qdot_max_rad_s: vec![2.0, 1.5, 3.0],
        qddot_max_rad_s2: vec![10.0, 8.0, 12.0],
    }
}

#[test]
fn eq_10_cubic_law_peaks_at_the_speed_limit() {
    let l = limits();
    let t = point_to_point(MotionLaw::Cubic, &l, &[0.0, 0.0, 0.0], &[1.0, -1.2, 0.3]);
    assert!((t.duration_s() - 1.5 * 1.2 / 1.5).abs() < 1e-12);
    assert!((t.peak_speed_ratio(&l.qdot_max_rad_s) - 1.0).abs() < 1e-9);
    assert_eq!(t.eval(t.duration_s()), vec![1.0, -1.2, 0.3]);
}

#[test]
fn trapezoid_reaches_end_and_respects_limits() {
    let l = limits();
    let t = point_to_point(MotionLaw::Trapezoidal, &l, &[0.0, 0.0, 0.0], &[2.0, 0.1, -1.0]);
    let q = t.eval(t.duration_s());
    for (a, b) in q.iter().zip([2.0, 0.1, -1.0]) {
        assert!((a - b).abs() < 1e-9);
    }
    // Slowest joint: 2 rad at 2 rad/s with 10 rad/s^2 -> 1 + 0.2 s.
    assert!((t.duration_s() - 1.2).abs() < 1e-12);
}

#[test]
fn stopping_at_waypoints_is_never_faster_than_the_direct_move() {
    let l = limits();
    let a = vec![0.1, 0.2, 0.3];
    let b = vec![-0.4, 0.9, 0.0];
    for law in [MotionLaw::Cubic, MotionLaw::Trapezoidal] {
        let direct = point_to_point(law, &l, &a, &b);
        assert_eq!(stop_at_waypoints(law, &l, &[a.clone(), b.clone()]), direct);
        // A via point on the straight joint path, one off it.
        for via in [vec![-0.15, 0.55, 0.15], vec![0.3, 0.4, -0.2]] {
            let s = stop_at_waypoints(law, &l, &[a.clone(), via.clone(), b.clone()]);
            assert!(s.duration_s() >= direct.duration_s() - 1e-12, "{law:?} {via:?}");
            let k = s.joints[0].knots_s[1];
            for (x, y) in s.eval(k).iter().zip(&via) {
                assert!((x - y).abs() < 1e-9);
            }
            assert!(s.peak_speed_ratio(&l.qdot_max_rad_s) <= 1.0 + 1e-9);
        }
    }
}

#[test]
fn chained_moves_are_the_stop_at_waypoints_motion() {
    let l = limits();
    let w = [vec![0.1, 0.2, 0.3], vec![-0.4, 0.9, 0.0], vec![0.5, 0.5, 0.5]];
    for law in [MotionLaw::Cubic, MotionLaw::Trapezoidal] {
        let chained = point_to_point(law, &l, &w[0], &w[1]).then(&point_to_point(law, &l, &w[1], &w[2]));
        assert_eq!(chained, stop_at_waypoints(law, &l, &w));
    }
}

#[test]
fn spline_with_two_waypoints_is_the_cubic_law() {
    let l = limits();
    let a = vec![0.1, 0.2, 0.3];
    let b = vec![-0.4, 0.9, 0.0];
    let s = spline_through(&l, &[a.clone(), b.clone()]);
    let p = point_to_point(MotionLaw::Cubic, &l, &a, &b);
    assert!((s.duration_s() - p.duration_s()).abs() < 1e-12);
}

proptest! {
    #[test]
    fn spline_passes_through_waypoints_within_speed_limits(
        pts in proptest::collection::vec(proptest::collection::vec(-3.0f64..3.0, 3), 2..6)
    ) {
        let l = limits();
        let s = spline_through(&l, &pts);
        for (k, w) in pts.iter().enumerate() {
            let q = s.eval(s.joints[0].knots_s[k]);
            for j in 0..3 { prop_assert!((q[j] - w[j]).abs() < 1e-9); }
        }
        prop_assert!(s.peak_speed_ratio(&l.qdot_max_rad_s) <= 1.0 + 1e-9);
        // Sampled finite differences agree with the analytic peak bound.
        let n = 400;
        let d = s.duration_s();
        let mut prev = s.eval(0.0);
        for i in 1..=n {
            let t = d * i as f64 / n as f64;
            let q = s.eval(t);
            for j in 0..3 {
                prop_assert!((q[j] - prev[j]).abs() / (d / n as f64) <= l.qdot_max_rad_s[j] * (1.0 + 1e-6));
            }
            prev = q;
        }
    }

    #[test]
    fn variation_bounds_every_displacement_and_adds_up(
        pts in proptest::collection::vec(proptest::collection::vec(-3.0f64..3.0, 3), 2..6),
        spline in proptest::bool::ANY,
        a in 0.0f64..1.0,
        b in 0.0f64..1.0,
    ) {
        let l = limits();
        let s = if spline { spline_through(&l, &pts) } else { stop_at_waypoints(MotionLaw::Trapezoidal, &l, &pts) };
        let d = s.duration_s();
        let (t0, t1) = (a.min(b) * d, a.max(b) * d);
        let mut tv = vec![0.0; 3];
        s.variation_into(t0, t1, &mut tv);
        // Dense sampling: every displacement from q(t0) stays within the
        // variation, and the sampled path length approaches it from below.
        let n = 2000;
        let q0 = s.eval(t0);
        let mut prev = q0.clone();
        let mut walked = [0.0; 3];
        for i in 1..=n {
            let q = s.eval(t0 + (t1 - t0) * i as f64 / n as f64);
            for j in 0..3 {
                prop_assert!((q[j] - q0[j]).abs() <= tv[j] + 1e-9);
                walked[j] += (q[j] - prev[j]).abs();
            }
            prev = q;
        }
        for j in 0..3 {
            prop_assert!(walked[j] <= tv[j] + 1e-9 && walked[j] >= tv[j] * (1.0 - 1e-3) - 1e-9);
        }
        let mut first = vec![0.0; 3];
        let mut second = vec![0.0; 3];
        let tm = 0.5 * (t0 + t1);
        s.variation_into(t0, tm, &mut first);
        s.variation_into(tm, t1, &mut second);
        for j in 0..3 {
            prop_assert!((first[j] + second[j] - tv[j]).abs() < 1e-9);
        }
    }

    #[test]
    fn trapezoid_is_never_slower_than_needed(dq in -4.0f64..4.0) {
        let l = limits();
        let t = point_to_point(MotionLaw::Trapezoidal, &l, &[0.0, 0.0, 0.0], &[dq, 0.0, 0.0]);
        prop_assert!(t.duration_s() >= dq.abs() / l.qdot_max_rad_s[0] - 1e-12);
        prop_assert!((t.eval(t.duration_s())[0] - dq).abs() < 1e-9);
    }
}

#[test]
fn copy_from_makes_an_equal_trajectory_of_any_shape() {
    let l = limits();
    let long = stop_at_waypoints(
        MotionLaw::Cubic,
        &l,
        &[vec![0.0; 3], vec![1.0, 0.5, -0.2], vec![0.3, -0.4, 0.9]],
    );
    let short = point_to_point(MotionLaw::Cubic, &l, &[0.0; 3], &[0.2, 0.1, 0.0]);
    let mut t = short.clone();
    t.copy_from(&long);
    assert_eq!(t, long);
    t.copy_from(&short);
    assert_eq!(t, short);
    let mut fewer = Trajectory {
        joints: vec![short.joints[0].clone()],
    };
    fewer.copy_from(&long);
    assert_eq!(fewer, long);
}
