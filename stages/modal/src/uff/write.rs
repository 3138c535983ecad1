//! Writing UFF dataset 58 (ASCII) / 58b (binary) and dataset 55 mode shapes.

use std::fmt::Write as _;

use super::{direction_code, node_number, Abscissa, Ordinate, Uff58};
use crate::frf::C64;
use crate::lsfd::LsfdResult;
use crate::recording::PointId;

/// C-style `%W.Pe` (two-digit signed exponent), right-aligned in `width`.
fn fmt_e(x: f64, width: usize, prec: usize) -> String {
    if !x.is_finite() {
        return format!("{x:>width$}");
    }
    let s = format!("{x:.prec$e}");
    let (mant, exp) = s.split_once('e').expect("`e` format has an exponent");
    let e: i32 = exp.parse().expect("exponent is an integer");
    let body = format!("{mant}e{}{:02}", if e < 0 { '-' } else { '+' }, e.abs());
    format!("{body:>width$}")
}

/// Writes one dataset 58 (ASCII) or 58b (binary, little-endian doubles as pyuff writes).
pub fn write_uff58(ds: &Uff58, binary: bool) -> Vec<u8> {
    let even = matches!(ds.abscissa, Abscissa::Even { .. });
    let is_complex = matches!(ds.data, Ordinate::Complex(_));
    let double = ds.double || binary;
    let ord_type = match (is_complex, double) {
        (false, false) => 2,
        (false, true) => 4,
        (true, false) => 5,
        (true, true) => 6,
    };
    let n = ds.data.len();
    let x = ds.x();
    let mut values = Vec::with_capacity(3 * n);
    for i in 0..n {
        if !even {
            values.push(x[i]);
        }
        match &ds.data {
            Ordinate::Real(v) => values.push(v[i]),
            Ordinate::Complex(v) => {
                values.push(v[i].re);
                values.push(v[i].im);
            }
        }
    }
    let mut s = String::new();
    let _ = write!(s, "{:>6}\n{:>6}", -1, 58);
    if binary {
        let n_bytes = values.len() * 8;
        let _ = writeln!(
            s,
            "b{:>6}{:>6}{:>12}{:>12}{:>6}{:>6}{:>12}{:>12}",
            1, 2, 11, n_bytes, 0, 0, 0, 0
        );
    } else {
        let _ = writeln!(s, "{:>74}", " ");
    }
    for id in &ds.id {
        let _ = writeln!(s, "{:<80}", if id.is_empty() { "NONE" } else { id });
    }
    let name = |e: &str| {
        if e.is_empty() {
            "NONE".to_string()
        } else {
            e.to_string()
        }
    };
    let _ = writeln!(
        s,
        "{:>5}{:>10}{:>5}{:>10} {:>10}{:>10}{:>4} {:>10}{:>10}{:>4}",
        ds.func_type,
        ds.func_id,
        ds.version,
        ds.load_case,
        name(&ds.response_entity),
        ds.response_node,
        ds.response_dir,
        name(&ds.reference_entity),
        ds.reference_node,
        ds.reference_dir
    );
    let (min, inc) = match ds.abscissa {
        Abscissa::Even { min, inc } => (min, inc),
        Abscissa::Uneven(_) => (0.0, 0.0),
    };
    let _ = writeln!(
        s,
        "{:>10}{:>10}{:>10}{}{}{}",
        ord_type,
        n,
        i32::from(even),
        fmt_e(min, 13, 5),
        fmt_e(inc, 13, 5),
        fmt_e(ds.z_axis_value, 13, 5)
    );
    for a in &ds.axes {
        let _ = writeln!(
            s,
            "{:>10}{:>5}{:>5}{:>5} {:<20} {:<20}",
            a.spec_data_type,
            a.len_unit_exp,
            a.force_unit_exp,
            a.temp_unit_exp,
            name(&a.label),
            name(&a.units_label)
        );
    }
    let mut out = s.into_bytes();
    if binary {
        for v in &values {
            out.extend_from_slice(&v.to_le_bytes());
        }
    } else {
        let mut body = String::new();
        let (widths, prec, per_line): (&[usize], &[usize], usize) = match (double, even, is_complex) {
            (false, _, _) => (&[13], &[5], 6),
            (true, true, _) => (&[20], &[11], 4),
            (true, false, false) => (&[13, 20], &[5, 11], 4),
            (true, false, true) => (&[13, 20, 20], &[5, 11, 11], 3),
        };
        for (i, v) in values.iter().enumerate() {
            let k = i % widths.len();
            body.push_str(&fmt_e(*v, widths[k], prec[k]));
            if (i + 1) % per_line == 0 || i + 1 == values.len() {
                body.push('\n');
            }
        }
        out.extend_from_slice(body.as_bytes());
    }
    out.extend_from_slice(format!("{:>6}\n", -1).as_bytes());
    out
}

/// Dataset 55 (data at nodes) for each identified mode: analysis type 3
/// (complex eigenvalue), 3 translations per node, complex residues as the
/// shape, eigenvalue lambda_r in record 8. Node numbers as `node_number`.
pub fn write_uff55(fit: &LsfdResult, title: &str) -> String {
    let mut points: Vec<PointId> = fit.channels.iter().map(|(r, _)| r.point.clone()).collect();
    points.sort();
    points.dedup();
    let mut s = String::new();
    for (r, lambda) in fit.poles.iter().enumerate() {
        let _ = writeln!(s, "{:>6}\n{:>6}{:>74}", -1, 55, " ");
        for id in [
            title.to_string(),
            format!("mode {}", r + 1),
            "NONE".into(),
            "NONE".into(),
            "NONE".into(),
        ] {
            let _ = writeln!(s, "{id:<80}");
        }
        let _ = writeln!(s, "{:>10}{:>10}{:>10}{:>10}{:>10}{:>10}", 1, 3, 2, 8, 5, 3);
        let _ = writeln!(s, "{:>10}{:>10}{:>10}{:>10}", 2, 6, 1, r + 1);
        let _ = writeln!(
            s,
            "{}{}{}{}{}{}",
            fmt_e(lambda.re, 13, 5),
            fmt_e(lambda.im, 13, 5),
            fmt_e(0.0, 13, 5),
            fmt_e(0.0, 13, 5),
            fmt_e(0.0, 13, 5),
            fmt_e(0.0, 13, 5)
        );
        for p in &points {
            let mut v = [C64::new(0.0, 0.0); 3];
            for (c, (resp, _)) in fit.channels.iter().enumerate() {
                if &resp.point == p {
                    v[direction_code(resp.axis) as usize - 1] = fit.residues[r][c];
                }
            }
            let _ = writeln!(s, "{:>10}", node_number(p, &points));
            let _ = writeln!(
                s,
                "{}",
                v.iter()
                    .map(|c| fmt_e(c.re, 13, 5) + &fmt_e(c.im, 13, 5))
                    .collect::<String>()
            );
        }
        let _ = writeln!(s, "{:>6}", -1);
    }
    s
}
