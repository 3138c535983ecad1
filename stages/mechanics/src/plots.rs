//! SVG plots in the style of the thesis' figures, returned as strings (no
//! file IO): natural frequencies vs q2 (Figure 75), forced responses
//! (Figures 76-77), PTP joint trajectories and torques (Figures 71-73),
//! end-effector paths (Figure 74) and the Mozzi axis of a deflection in two
//! views (Figures 63-69). Text uses plotters' built-in font metrics, so no
//! system font is needed.

use nalgebra::{Point3, Vector3};
use plotters::coord::Shift;
use plotters::prelude::*;
use thiserror::Error;

use crate::compliance::ScrewAxis;
use crate::flatness::TrajectorySample;
use crate::response::ResponseRow;
use crate::underactuated::NaturalFrequencyRow;
use crate::ArmSystem;

/// A plot could not be drawn.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum PlotError {
    /// Nothing to plot.
    #[error("plot {0}: no data")]
    NoData(&'static str),
    /// The drawing backend failed.
    #[error("plot {plot}: {message}")]
    Backend {
        /// Which plot.
        plot: &'static str,
        /// The backend's message.
        message: String,
    },
}

const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
];

fn backend_err<E: std::fmt::Display>(plot: &'static str) -> impl Fn(E) -> PlotError {
    move |e| PlotError::Backend {
        plot,
        message: e.to_string(),
    }
}

/// (min, max) of the values, padded by 5 %; a flat range is widened.
fn padded(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    if !lo.is_finite() {
        return None;
    }
    let pad = if hi > lo {
        0.05 * (hi - lo)
    } else {
        0.5 * lo.abs().max(1.0)
    };
    Some((lo - pad, hi + pad))
}

type Series = (String, RGBColor, Vec<(f64, f64)>, bool);

/// A named, coloured series without the dashed flag.
type Curve<'a> = (&'a str, RGBColor, Vec<(f64, f64)>);

/// One x-y chart with named line series (dashed when the flag is set) and
/// optional vertical marker lines.
fn line_chart(
    area: &DrawingArea<SVGBackend<'_>, Shift>,
    plot: &'static str,
    caption: &str,
    (x_label, y_label): (&str, &str),
    series: &[Series],
    markers_x: &[f64],
) -> Result<(), PlotError> {
    let xs = padded(series.iter().flat_map(|s| s.2.iter().map(|p| p.0))).ok_or(PlotError::NoData(plot))?;
    let ys = padded(series.iter().flat_map(|s| s.2.iter().map(|p| p.1))).ok_or(PlotError::NoData(plot))?;
    let err = backend_err(plot);
    let mut chart = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(60)
        .build_cartesian_2d(xs.0..xs.1, ys.0..ys.1)
        .map_err(&err)?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(y_label)
        .draw()
        .map_err(&err)?;
    for &x in markers_x {
        chart
            .draw_series(DashedLineSeries::new(
                vec![(x, ys.0), (x, ys.1)],
                4,
                4,
                BLACK.stroke_width(1),
            ))
            .map_err(&err)?;
    }
    for (name, color, points, dashed) in series {
        let style = color.stroke_width(2);
        let drawn = if *dashed {
            chart.draw_series(DashedLineSeries::new(points.clone(), 6, 4, style))
        } else {
            chart.draw_series(LineSeries::new(points.clone(), style))
        }
        .map_err(&err)?;
        let c = *color;
        drawn
            .label(name.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(&err)?;
    Ok(())
}

fn svg(
    plot: &'static str,
    size: (u32, u32),
    draw: impl FnOnce(&DrawingArea<SVGBackend<'_>, Shift>) -> Result<(), PlotError>,
) -> Result<String, PlotError> {
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, size).into_drawing_area();
        root.fill(&WHITE).map_err(backend_err(plot))?;
        draw(&root)?;
        root.present().map_err(backend_err(plot))?;
    }
    Ok(out)
}

/// Figure 75: natural frequencies of both arms vs q2; the under-actuated
/// arm solid, the fully actuated arm dashed.
pub fn natural_frequencies_svg(rows: &[NaturalFrequencyRow]) -> Result<String, PlotError> {
    let mut series: Vec<Series> = Vec::new();
    for (system, dashed, label) in [
        (ArmSystem::Underactuated, false, "3-DOF under-actuated"),
        (ArmSystem::FullyActuated, true, "2-DOF fully actuated"),
    ] {
        let modes = rows
            .iter()
            .filter(|r| r.system == system)
            .map(|r| r.mode)
            .max()
            .unwrap_or(0);
        for mode in 1..=modes {
            let mut pts: Vec<(f64, f64)> = rows
                .iter()
                .filter(|r| r.system == system && r.mode == mode)
                .map(|r| (r.q2_rad.to_degrees(), r.freq_hz))
                .collect();
            pts.sort_by(|a, b| a.0.total_cmp(&b.0));
            let color = PALETTE[(mode - 1 + if dashed { 1 } else { 0 }) % PALETTE.len()];
            series.push((format!("{label}, mode {mode}"), color, pts, dashed));
        }
    }
    svg("natural_frequencies", (800, 500), |root| {
        line_chart(
            root,
            "natural_frequencies",
            "Natural frequencies vs q2 (eq. 54, Figure 75)",
            ("q2 [deg]", "f [Hz]"),
            &series,
            &[],
        )
    })
}

/// Figures 76-77: joint and end-effector response amplitudes of one arm at
/// one rest configuration, on a log scale (the thesis divides J3 by 300 on a
/// linear one instead), with dashed lines at `natural_hz`.
pub fn response_svg(
    rows: &[ResponseRow],
    system: ArmSystem,
    q2_rad: f64,
    natural_hz: &[f64],
) -> Result<String, PlotError> {
    let sel: Vec<&ResponseRow> = rows
        .iter()
        .filter(|r| r.system == system && (r.q2_rad - q2_rad).abs() < 1e-12)
        .collect();
    if sel.is_empty() {
        return Err(PlotError::NoData("response"));
    }
    let mut series: Vec<Curve<'_>> = vec![
        (
            "J1 [rad]",
            PALETTE[0],
            sel.iter().map(|r| (r.freq_hz, r.amp_q1_rad)).collect(),
        ),
        (
            "J2 [rad]",
            PALETTE[1],
            sel.iter().map(|r| (r.freq_hz, r.amp_q2_rad)).collect(),
        ),
    ];
    if sel.iter().any(|r| r.amp_q3_rad.is_some()) {
        series.push((
            "J3 [rad]",
            PALETTE[2],
            sel.iter()
                .filter_map(|r| r.amp_q3_rad.map(|a| (r.freq_hz, a)))
                .collect(),
        ));
    }
    series.push((
        "end effector [m]",
        BLACK,
        sel.iter().map(|r| (r.freq_hz, r.ee_amplitude_m)).collect(),
    ));
    let positive = |v: f64| v.is_finite() && v > 0.0;
    let (x_lo, x_hi) = padded(sel.iter().map(|r| r.freq_hz)).ok_or(PlotError::NoData("response"))?;
    let (y_lo, y_hi) = series
        .iter()
        .flat_map(|s| s.2.iter().map(|p| p.1))
        .filter(|v| positive(*v))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    if !y_lo.is_finite() {
        return Err(PlotError::NoData("response"));
    }
    let (y_lo, y_hi) = (y_lo / 2.0, y_hi * 2.0);
    let caption = format!(
        "{} arm, q2 = {:.0} deg: amplitudes under F = sin(wt)",
        match system {
            ArmSystem::Underactuated => "Under-actuated",
            ArmSystem::FullyActuated => "Fully actuated",
        },
        q2_rad.to_degrees()
    );
    svg("response", (800, 500), |root| {
        let err = backend_err("response");
        let mut chart = ChartBuilder::on(root)
            .caption(caption.as_str(), ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(70)
            .build_cartesian_2d(x_lo..x_hi, (y_lo..y_hi).log_scale())
            .map_err(&err)?;
        chart
            .configure_mesh()
            .x_desc("f [Hz]")
            .y_desc("amplitude")
            .y_label_formatter(&|v| format!("{v:.0e}"))
            .draw()
            .map_err(&err)?;
        for &f in natural_hz {
            chart
                .draw_series(DashedLineSeries::new(
                    vec![(f, y_lo), (f, y_hi)],
                    4,
                    4,
                    BLACK.stroke_width(1),
                ))
                .map_err(&err)?;
        }
        for (name, color, points) in &series {
            let c = *color;
            chart
                .draw_series(LineSeries::new(
                    points.iter().copied().filter(|p| positive(p.1)),
                    c.stroke_width(2),
                ))
                .map_err(&err)?
                .label(*name)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(&err)?;
        Ok(())
    })
}

/// Figures 71-73: joint angles (top) and actuator torques (bottom) of both
/// arms for one movement time.
pub fn trajectory_svg(samples: &[TrajectorySample], t_f_s: f64) -> Result<String, PlotError> {
    let sel: Vec<&TrajectorySample> = samples.iter().filter(|s| s.t_f_s == t_f_s).collect();
    if sel.is_empty() {
        return Err(PlotError::NoData("trajectory"));
    }
    let of = |sys: ArmSystem| sel.iter().filter(move |s| s.system == sys);
    let ua = ArmSystem::Underactuated;
    let fa = ArmSystem::FullyActuated;
    let angles: Vec<Series> = vec![
        (
            "q1 under-act. [deg]".into(),
            PALETTE[0],
            of(ua).map(|s| (s.time_s, s.q1_rad.to_degrees())).collect(),
            false,
        ),
        (
            "q2 under-act. [deg]".into(),
            PALETTE[1],
            of(ua).map(|s| (s.time_s, s.q2_rad.to_degrees())).collect(),
            false,
        ),
        (
            "q3 passive [deg]".into(),
            PALETTE[2],
            of(ua)
                .filter_map(|s| s.q3_rad.map(|q| (s.time_s, q.to_degrees())))
                .collect(),
            false,
        ),
        (
            "q1' fully act. [deg]".into(),
            PALETTE[0],
            of(fa).map(|s| (s.time_s, s.q1_rad.to_degrees())).collect(),
            true,
        ),
        (
            "q2' fully act. [deg]".into(),
            PALETTE[1],
            of(fa).map(|s| (s.time_s, s.q2_rad.to_degrees())).collect(),
            true,
        ),
    ];
    let torques: Vec<Series> = vec![
        (
            "tau1 under-act.".into(),
            PALETTE[0],
            of(ua).map(|s| (s.time_s, s.tau1_n_m)).collect(),
            false,
        ),
        (
            "tau2 under-act.".into(),
            PALETTE[1],
            of(ua).map(|s| (s.time_s, s.tau2_n_m)).collect(),
            false,
        ),
        (
            "tau1 fully act.".into(),
            PALETTE[0],
            of(fa).map(|s| (s.time_s, s.tau1_n_m)).collect(),
            true,
        ),
        (
            "tau2 fully act.".into(),
            PALETTE[1],
            of(fa).map(|s| (s.time_s, s.tau2_n_m)).collect(),
            true,
        ),
    ];
    svg("trajectory", (800, 800), |root| {
        let (top, bottom) = root.split_vertically(400);
        line_chart(
            &top,
            "trajectory",
            &format!("PTP move, T_f = {t_f_s} s: joints"),
            ("t [s]", "angle [deg]"),
            &angles,
            &[],
        )?;
        line_chart(
            &bottom,
            "trajectory",
            "actuator torques",
            ("t [s]", "torque [N m]"),
            &torques,
            &[],
        )
    })
}

/// Figure 74: end-effector paths of the under-actuated arm for every T_f and
/// of the fully actuated arm (the same for every T_f).
pub fn end_effector_paths_svg(samples: &[TrajectorySample]) -> Result<String, PlotError> {
    let mut t_fs: Vec<f64> = samples.iter().map(|s| s.t_f_s).collect();
    t_fs.sort_by(|a, b| a.total_cmp(b));
    t_fs.dedup();
    let mut series: Vec<Series> = t_fs
        .iter()
        .enumerate()
        .map(|(i, &t)| {
            (
                format!("under-actuated, T_f = {t} s"),
                PALETTE[i % PALETTE.len()],
                samples
                    .iter()
                    .filter(|s| s.t_f_s == t && s.system == ArmSystem::Underactuated)
                    .map(|s| (s.ee_x_m, s.ee_y_m))
                    .collect(),
                false,
            )
        })
        .collect();
    if let Some(&t) = t_fs.first() {
        series.push((
            "fully actuated".into(),
            BLACK,
            samples
                .iter()
                .filter(|s| s.t_f_s == t && s.system == ArmSystem::FullyActuated)
                .map(|s| (s.ee_x_m, s.ee_y_m))
                .collect(),
            true,
        ));
    }
    svg("end_effector_paths", (700, 700), |root| {
        line_chart(
            root,
            "end_effector_paths",
            "End-effector paths (Figure 74)",
            ("x [m]", "y [m]"),
            &series,
            &[],
        )
    })
}

/// What a Mozzi-axis figure shows, world frame.
#[derive(Debug, Clone, PartialEq)]
pub struct MozziScene {
    /// Joint origins along the arm, base first, then the tool point \[m\].
    pub arm_points_m: Vec<Point3<f64>>,
    /// Point of application of the force \[m\].
    pub point_m: Point3<f64>,
    /// Force \[N\].
    pub force_n: Vector3<f64>,
    /// Displacement of the point of application dO_t \[m\].
    pub displacement_m: Vector3<f64>,
    /// The Mozzi axis.
    pub axis: ScrewAxis,
}

/// Figures 63-69: side view (x0-z0) and top view (x0-y0) of the arm, the
/// force (scaled to 0.15 m), dO_t (scaled to 0.15 m) and the Mozzi axis.
pub fn mozzi_svg(scene: &MozziScene, title: &str) -> Result<String, PlotError> {
    if scene.arm_points_m.is_empty() {
        return Err(PlotError::NoData("mozzi"));
    }
    let arrow = |v: &Vector3<f64>| {
        let n = v.norm();
        if n > 0.0 {
            v * (0.15 / n)
        } else {
            *v
        }
    };
    let f_tip = scene.point_m + arrow(&scene.force_n);
    let d_tip = scene.point_m + arrow(&scene.displacement_m);
    let axis_line: Option<(Point3<f64>, Point3<f64>)> = match scene.axis {
        ScrewAxis::Screw { direction, point_m, .. } => Some((
            point_m - direction.into_inner() * 1.0,
            point_m + direction.into_inner() * 1.0,
        )),
        _ => None,
    };
    let views: [(&str, usize, usize); 2] = [("side view x0-z0", 0, 2), ("top view x0-y0", 0, 1)];
    svg("mozzi", (1000, 500), |root| {
        let panels = root.split_evenly((1, 2));
        for (panel, (name, i, j)) in panels.iter().zip(views) {
            let pr = |p: &Point3<f64>| (p[i], p[j]);
            let mut all: Vec<(f64, f64)> = scene.arm_points_m.iter().map(pr).collect();
            all.extend([pr(&scene.point_m), pr(&f_tip), pr(&d_tip)]);
            let (lo, hi) = all.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
                (a.min(p.0).min(p.1), b.max(p.0).max(p.1))
            });
            let (lo, hi) = (lo - 0.1, hi + 0.1);
            let err = backend_err("mozzi");
            let mut chart = ChartBuilder::on(panel)
                .caption(format!("{title}: {name}"), ("sans-serif", 16))
                .margin(10)
                .x_label_area_size(30)
                .y_label_area_size(45)
                .build_cartesian_2d(lo..hi, lo..hi)
                .map_err(&err)?;
            chart.configure_mesh().draw().map_err(&err)?;
            chart
                .draw_series(LineSeries::new(
                    scene.arm_points_m.iter().map(pr),
                    BLACK.stroke_width(3),
                ))
                .map_err(&err)?
                .label("arm")
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(3)));
            chart
                .draw_series(LineSeries::new(
                    vec![pr(&scene.point_m), pr(&f_tip)],
                    PALETTE[1].stroke_width(2),
                ))
                .map_err(&err)?
                .label("F")
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], PALETTE[1].stroke_width(2)));
            chart
                .draw_series(LineSeries::new(
                    vec![pr(&scene.point_m), pr(&d_tip)],
                    PALETTE[2].stroke_width(2),
                ))
                .map_err(&err)?
                .label("dO_t")
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], PALETTE[2].stroke_width(2)));
            if let Some((a, b)) = axis_line {
                chart
                    .draw_series(DashedLineSeries::new(
                        vec![pr(&a), pr(&b)],
                        8,
                        4,
                        PALETTE[0].stroke_width(2),
                    ))
                    .map_err(&err)?
                    .label("Mozzi axis")
                    .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], PALETTE[0].stroke_width(2)));
            }
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .draw()
                .map_err(&err)?;
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::flatness::{ptp_moves, PtpParams};
    use crate::planar::ArmParams;
    use crate::underactuated::natural_frequency_curve;

    #[test]
    fn figure_75_and_74_plots_are_svg_with_every_series() {
        let p = ArmParams::default();
        let q2: Vec<f64> = (0..19).map(|i| (-180.0 + 20.0 * i as f64).to_radians()).collect();
        let svg = natural_frequencies_svg(&natural_frequency_curve(&p, &q2).unwrap()).unwrap();
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
        for label in [
            "3-DOF under-actuated, mode 3",
            "2-DOF fully actuated, mode 2",
            "q2 [deg]",
        ] {
            assert!(svg.contains(label), "missing {label}");
        }
        let (ua, fa) = (p.underactuated().unwrap(), p.fully_actuated().unwrap());
        let samples = ptp_moves(
            &ua,
            &fa,
            &PtpParams {
                samples: 21,
                ..Default::default()
            },
        )
        .unwrap();
        let paths = end_effector_paths_svg(&samples).unwrap();
        assert!(paths.contains("T_f = 0.8 s") && paths.contains("fully actuated"));
        let traj = trajectory_svg(&samples, 2.0).unwrap();
        assert!(traj.contains("q3 passive") && traj.contains("tau2 fully act."));
        assert_eq!(trajectory_svg(&samples, 3.0), Err(PlotError::NoData("trajectory")));
        assert_eq!(
            natural_frequencies_svg(&[]),
            Err(PlotError::NoData("natural_frequencies"))
        );
    }
}
