//! TSPLIB 95 reader (Reinelt 1991, "TSPLIB 95" documentation): TYPE TSP and
//! GTSP; EDGE_WEIGHT_TYPE EUC_2D, CEIL_2D, ATT, GEO and EXPLICIT (FULL_MATRIX,
//! UPPER_ROW, LOWER_ROW, UPPER_DIAG_ROW, LOWER_DIAG_ROW); GTSP_SET_SECTION;
//! and `.opt.tour` files. Distances follow TSPLIB's integer rules exactly:
//! nint(x) = (int)(x + 0.5); GEO with PI = 3.141592, RRR = 6378.388 and
//! DDD.MM coordinates truncated to whole degrees; ATT pseudo-Euclidean.

use crate::error::SequenceError;
use crate::matrix::CostMatrix;

/// Problem type of a TSPLIB file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TsplibKind {
    /// Symmetric TSP.
    Tsp,
    /// Generalized TSP with node sets.
    Gtsp,
}

/// A parsed TSPLIB instance.
#[derive(Debug, Clone, PartialEq)]
pub struct TsplibInstance {
    /// NAME field.
    pub name: String,
    /// TYPE field.
    pub kind: TsplibKind,
    /// Integer edge weights per TSPLIB's rules.
    pub costs: CostMatrix,
    /// GTSP sets (0-based node ids); empty for TSP.
    pub sets: Vec<Vec<usize>>,
}

fn perr(line: usize, message: impl Into<String>) -> SequenceError {
    SequenceError::Parse {
        line,
        message: message.into(),
    }
}

/// Splits "KEY : value" / "KEY: value" / "KEY" lines.
fn key_value(line: &str) -> (String, String) {
    match line.split_once(':') {
        Some((k, v)) => (k.trim().to_ascii_uppercase(), v.trim().to_string()),
        None => (line.trim().to_ascii_uppercase(), String::new()),
    }
}

fn is_keyword_line(line: &str) -> bool {
    line.trim_start()
        .chars()
        .next()
        .is_some_and(|c| c.is_ascii_alphabetic())
}

#[inline]
fn nint(x: f64) -> f64 {
    (x + 0.5).floor()
}

/// Radians of a TSPLIB GEO coordinate DDD.MM.
fn geo_radians(x: f64) -> f64 {
    // TSPLIB's truncated constant, not std's PI: the reference distances depend on it.
    #[allow(clippy::approx_constant)]
    const PI: f64 = 3.141592;
    let deg = x.trunc();
    let min = x - deg;
    PI * (deg + 5.0 * min / 3.0) / 180.0
}

/// Parses a TSPLIB TSP or GTSP file.
pub fn parse_tsplib(text: &str) -> Result<TsplibInstance, SequenceError> {
    let lines: Vec<&str> = text.lines().collect();
    let mut name = String::new();
    let mut kind = None;
    let mut dim: Option<usize> = None;
    let mut n_sets: Option<usize> = None;
    let mut weight_type = String::new();
    let mut weight_format = String::new();
    let mut coords: Vec<Option<(f64, f64)>> = Vec::new();
    let mut weights: Vec<f64> = Vec::new();
    let mut weights_line = 0;
    let mut sets: Vec<Vec<usize>> = Vec::new();
    let mut k = 0;
    let need_dim = |dim: Option<usize>, line: usize| dim.ok_or_else(|| perr(line, "section before DIMENSION"));
    while k < lines.len() {
        let line = lines[k].trim();
        k += 1;
        if line.is_empty() {
            continue;
        }
        let (key, value) = key_value(line);
        match key.as_str() {
            "NAME" => name = value,
            "COMMENT" | "DISPLAY_DATA_TYPE" | "NODE_COORD_TYPE" => {}
            "TYPE" => {
                kind = Some(match value.to_ascii_uppercase().as_str() {
                    "TSP" => TsplibKind::Tsp,
                    "GTSP" => TsplibKind::Gtsp,
                    other => return Err(perr(k, format!("TYPE {other} is not supported (TSP, GTSP)"))),
                })
            }
            "DIMENSION" => {
                let d: usize = value
                    .parse()
                    .map_err(|_| perr(k, format!("DIMENSION '{value}' is not a number")))?;
                if d == 0 {
                    return Err(perr(k, "DIMENSION is 0"));
                }
                dim = Some(d);
            }
            "GTSP_SETS" => {
                n_sets = Some(
                    value
                        .parse()
                        .map_err(|_| perr(k, format!("GTSP_SETS '{value}' is not a number")))?,
                )
            }
            "EDGE_WEIGHT_TYPE" => weight_type = value.to_ascii_uppercase(),
            "EDGE_WEIGHT_FORMAT" => weight_format = value.to_ascii_uppercase(),
            "NODE_COORD_SECTION" => {
                let d = need_dim(dim, k)?;
                coords = vec![None; d];
                for _ in 0..d {
                    let Some(l) = lines.get(k) else {
                        return Err(perr(k, "NODE_COORD_SECTION ends early"));
                    };
                    k += 1;
                    let t: Vec<&str> = l.split_whitespace().collect();
                    if t.len() < 3 {
                        return Err(perr(k, "expected 'id x y'"));
                    }
                    let id: usize = t[0]
                        .parse()
                        .map_err(|_| perr(k, format!("'{}' is not a node id", t[0])))?;
                    let x: f64 = t[1]
                        .parse()
                        .map_err(|_| perr(k, format!("'{}' is not a coordinate", t[1])))?;
                    let y: f64 = t[2]
                        .parse()
                        .map_err(|_| perr(k, format!("'{}' is not a coordinate", t[2])))?;
                    if id == 0 || id > d || coords[id - 1].is_some() {
                        return Err(perr(k, format!("node id {id} is out of range or repeated")));
                    }
                    coords[id - 1] = Some((x, y));
                }
            }
            "EDGE_WEIGHT_SECTION" => {
                weights_line = k;
                while k < lines.len() && !is_keyword_line(lines[k]) {
                    for t in lines[k].split_whitespace() {
                        weights.push(t.parse().map_err(|_| perr(k + 1, format!("'{t}' is not a weight")))?);
                    }
                    k += 1;
                }
            }
            "GTSP_SET_SECTION" => {
                let d = need_dim(dim, k)?;
                while k < lines.len() && !is_keyword_line(lines[k]) {
                    let nums: Result<Vec<i64>, _> = lines[k].split_whitespace().map(|t| t.parse::<i64>()).collect();
                    let nums = nums.map_err(|_| perr(k + 1, "expected 'set_id node ... -1'"))?;
                    k += 1;
                    if nums.is_empty() {
                        continue;
                    }
                    let mut set = Vec::new();
                    for &v in &nums[1..] {
                        if v == -1 {
                            break;
                        }
                        if v < 1 || v as usize > d {
                            return Err(perr(k, format!("node id {v} is out of range 1..{d}")));
                        }
                        set.push(v as usize - 1);
                    }
                    sets.push(set);
                }
            }
            "DISPLAY_DATA_SECTION" => {
                while k < lines.len() && !is_keyword_line(lines[k]) {
                    k += 1;
                }
            }
            "EOF" => break,
            other => return Err(perr(k, format!("unsupported keyword {other}"))),
        }
    }
    let n = dim.ok_or_else(|| perr(lines.len(), "no DIMENSION"))?;
    let kind = kind.unwrap_or(TsplibKind::Tsp);
    if kind == TsplibKind::Gtsp {
        if let Some(m) = n_sets {
            if m != sets.len() {
                return Err(perr(
                    lines.len(),
                    format!("GTSP_SETS says {m} sets, GTSP_SET_SECTION has {}", sets.len()),
                ));
            }
        }
    }
    let point = |i: usize| coords.get(i).copied().flatten();
    let costs = match weight_type.as_str() {
        "EUC_2D" | "CEIL_2D" | "ATT" | "GEO" => {
            let pts: Vec<(f64, f64)> = (0..n)
                .map(|i| point(i).ok_or_else(|| perr(lines.len(), format!("node {} has no coordinates", i + 1))))
                .collect::<Result<_, _>>()?;
            let f: Box<dyn Fn(usize, usize) -> f64> = match weight_type.as_str() {
                "EUC_2D" => {
                    Box::new(|i, j| nint(((pts[i].0 - pts[j].0).powi(2) + (pts[i].1 - pts[j].1).powi(2)).sqrt()))
                }
                "CEIL_2D" => Box::new(|i, j| {
                    ((pts[i].0 - pts[j].0).powi(2) + (pts[i].1 - pts[j].1).powi(2))
                        .sqrt()
                        .ceil()
                }),
                "ATT" => Box::new(|i, j| {
                    let r = (((pts[i].0 - pts[j].0).powi(2) + (pts[i].1 - pts[j].1).powi(2)) / 10.0).sqrt();
                    let t = nint(r);
                    if t < r {
                        t + 1.0
                    } else {
                        t
                    }
                }),
                _ => {
                    let rad: Vec<(f64, f64)> = pts.iter().map(|&(x, y)| (geo_radians(x), geo_radians(y))).collect();
                    Box::new(move |i, j| {
                        const RRR: f64 = 6378.388;
                        let q1 = (rad[i].1 - rad[j].1).cos();
                        let q2 = (rad[i].0 - rad[j].0).cos();
                        let q3 = (rad[i].0 + rad[j].0).cos();
                        (RRR * (0.5 * ((1.0 + q1) * q2 - (1.0 - q1) * q3)).acos() + 1.0).floor()
                    })
                }
            };
            CostMatrix::from_fn(n, f)?
        }
        "EXPLICIT" => explicit_matrix(n, &weight_format, &weights, weights_line)?,
        "" => return Err(perr(lines.len(), "no EDGE_WEIGHT_TYPE")),
        other => return Err(perr(lines.len(), format!("EDGE_WEIGHT_TYPE {other} is not supported"))),
    };
    Ok(TsplibInstance {
        name,
        kind,
        costs,
        sets,
    })
}

/// Expands an EXPLICIT weight section into a full matrix.
fn explicit_matrix(n: usize, format: &str, w: &[f64], line: usize) -> Result<CostMatrix, SequenceError> {
    let pairs: Vec<(usize, usize)> = match format {
        "FULL_MATRIX" => (0..n).flat_map(|i| (0..n).map(move |j| (i, j))).collect(),
        "UPPER_ROW" => (0..n).flat_map(|i| ((i + 1)..n).map(move |j| (i, j))).collect(),
        "LOWER_ROW" => (0..n).flat_map(|i| (0..i).map(move |j| (i, j))).collect(),
        "UPPER_DIAG_ROW" => (0..n).flat_map(|i| (i..n).map(move |j| (i, j))).collect(),
        "LOWER_DIAG_ROW" => (0..n).flat_map(|i| (0..=i).map(move |j| (i, j))).collect(),
        other => return Err(perr(line, format!("EDGE_WEIGHT_FORMAT '{other}' is not supported"))),
    };
    if w.len() != pairs.len() {
        return Err(perr(
            line,
            format!(
                "{format} of dimension {n} needs {} weights, found {}",
                pairs.len(),
                w.len()
            ),
        ));
    }
    let mut data = vec![0.0; n * n];
    for (&(i, j), &v) in pairs.iter().zip(w) {
        data[i * n + j] = v;
        if format != "FULL_MATRIX" {
            data[j * n + i] = v;
        }
    }
    CostMatrix::from_flat(n, data)
}

/// Parses a `.opt.tour` file into 0-based node ids in visiting order.
pub fn parse_tour(text: &str) -> Result<Vec<usize>, SequenceError> {
    let mut tour = Vec::new();
    let mut in_section = false;
    for (k, line) in text.lines().enumerate() {
        let line = line.trim();
        if !in_section {
            if key_value(line).0 == "TOUR_SECTION" {
                in_section = true;
            }
            continue;
        }
        for t in line.split_whitespace() {
            if t == "EOF" {
                return Ok(tour);
            }
            let v: i64 = t.parse().map_err(|_| perr(k + 1, format!("'{t}' is not a node id")))?;
            if v == -1 {
                return Ok(tour);
            }
            if v < 1 {
                return Err(perr(k + 1, format!("node id {v} is not positive")));
            }
            tour.push(v as usize - 1);
        }
    }
    if in_section {
        Ok(tour)
    } else {
        Err(perr(text.lines().count(), "no TOUR_SECTION"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn explicit_formats_agree() {
        let full = "TYPE: TSP\nDIMENSION: 3\nEDGE_WEIGHT_TYPE: EXPLICIT\nEDGE_WEIGHT_FORMAT: FULL_MATRIX\nEDGE_WEIGHT_SECTION\n0 1 2\n1 0 3\n2 3 0\nEOF\n";
        let variants = [
            ("UPPER_ROW", "1 2\n3"),
            ("LOWER_ROW", "1\n2 3"),
            ("UPPER_DIAG_ROW", "0 1 2 0 3 0"),
            ("LOWER_DIAG_ROW", "0\n1 0\n2 3 0"),
        ];
        let reference = parse_tsplib(full).unwrap().costs;
        for (fmt, body) in variants {
            let text = format!("NAME : x\nTYPE : TSP\nDIMENSION : 3\nEDGE_WEIGHT_TYPE : EXPLICIT\nEDGE_WEIGHT_FORMAT : {fmt}\nEDGE_WEIGHT_SECTION\n{body}\nEOF\n");
            assert_eq!(parse_tsplib(&text).unwrap().costs, reference, "{fmt}");
        }
    }

    #[test]
    fn att_and_ceil_rounding() {
        let text = |t: &str| {
            format!("TYPE : TSP\nDIMENSION : 2\nEDGE_WEIGHT_TYPE : {t}\nNODE_COORD_SECTION\n1 0 0\n2 10 1\nEOF\n")
        };
        assert_eq!(parse_tsplib(&text("EUC_2D")).unwrap().costs.get(0, 1), 10.0);
        assert_eq!(parse_tsplib(&text("CEIL_2D")).unwrap().costs.get(0, 1), 11.0);
        // sqrt(101 / 10) = 3.178: nint gives 3 < 3.178, so ATT rounds up to 4.
        assert_eq!(parse_tsplib(&text("ATT")).unwrap().costs.get(0, 1), 4.0);
    }

    #[test]
    fn rejects_short_weight_sections_and_unknown_types() {
        let short = "TYPE : TSP\nDIMENSION : 3\nEDGE_WEIGHT_TYPE : EXPLICIT\nEDGE_WEIGHT_FORMAT : UPPER_ROW\nEDGE_WEIGHT_SECTION\n1 2\nEOF\n";
        assert!(matches!(parse_tsplib(short), Err(SequenceError::Parse { .. })));
        assert!(matches!(
            parse_tsplib("TYPE : ATSP\nDIMENSION : 3\n"),
            Err(SequenceError::Parse { line: 1, .. })
        ));
    }
}
