//! The validated symmetric cost matrix c_ij = c_ji of eq. 26, and a parser of
//! square CSV matrices (the CLI's `spindle sequence FILE.csv`).

use crate::error::SequenceError;

/// A square, symmetric matrix of finite non-negative costs; the diagonal is ignored.
#[derive(Debug, Clone, PartialEq)]
pub struct CostMatrix {
    n: usize,
    data: Vec<f64>,
}

/// Relative tolerance under which c_ij and c_ji count as equal.
const SYMMETRY_RTOL: f64 = 1e-9;

impl CostMatrix {
    /// Builds and validates a matrix from `n` rows of `n` costs.
    pub fn from_rows(rows: &[Vec<f64>]) -> Result<Self, SequenceError> {
        let n = rows.len();
        for (row, r) in rows.iter().enumerate() {
            if r.len() != n {
                return Err(SequenceError::NotSquare {
                    row,
                    len: r.len(),
                    expected: n,
                });
            }
        }
        Self::from_flat(n, rows.iter().flatten().copied().collect())
    }

    /// Builds and validates a matrix from row-major data of length `n * n`.
    pub fn from_flat(n: usize, mut data: Vec<f64>) -> Result<Self, SequenceError> {
        if n == 0 {
            return Err(SequenceError::Empty);
        }
        if data.len() != n * n {
            let row = data.len() / n;
            return Err(SequenceError::NotSquare {
                row,
                len: data.len() % n,
                expected: n,
            });
        }
        for i in 0..n {
            for j in 0..n {
                let v = data[i * n + j];
                if i != j && !(v.is_finite() && v >= 0.0) {
                    return Err(SequenceError::InvalidCost { i, j, value: v });
                }
            }
        }
        for i in 0..n {
            for j in (i + 1)..n {
                let (a, b) = (data[i * n + j], data[j * n + i]);
                if (a - b).abs() > SYMMETRY_RTOL * a.abs().max(b.abs()).max(1.0) {
                    return Err(SequenceError::Asymmetric { i, j, cij: a, cji: b });
                }
            }
            data[i * n + i] = 0.0;
        }
        Ok(Self { n, data })
    }

    /// Builds a matrix from a cost function of the (i, j) pair with i < j.
    pub fn from_fn(n: usize, f: impl Fn(usize, usize) -> f64) -> Result<Self, SequenceError> {
        if n == 0 {
            return Err(SequenceError::Empty);
        }
        let mut data = vec![0.0; n * n];
        for i in 0..n {
            for j in (i + 1)..n {
                let v = f(i, j);
                data[i * n + j] = v;
                data[j * n + i] = v;
            }
        }
        Self::from_flat(n, data)
    }

    /// Number of nodes.
    pub fn n(&self) -> usize {
        self.n
    }

    /// Cost of the connection i-j.
    #[inline]
    pub fn get(&self, i: usize, j: usize) -> f64 {
        self.data[i * self.n + j]
    }

    /// Row-major costs, `n * n` entries, zero diagonal.
    pub fn as_slice(&self) -> &[f64] {
        &self.data
    }

    /// Whether every cost is an integer (TSPLIB instances): bounds may then be rounded up.
    pub fn is_integral(&self) -> bool {
        self.data.iter().all(|v| v.fract() == 0.0)
    }

    /// Length of a closed tour visiting `tour` in order and returning to its first node.
    pub fn tour_length(&self, tour: &[usize]) -> f64 {
        let k = tour.len();
        (0..k).map(|p| self.get(tour[p], tour[(p + 1) % k])).sum()
    }

    /// Length of an open path visiting `path` in order.
    pub fn path_length(&self, path: &[usize]) -> f64 {
        path.windows(2).map(|w| self.get(w[0], w[1])).sum()
    }
}

/// Parses a square matrix of costs, one row per line, separated by commas,
/// semicolons or whitespace; blank lines and lines starting with `#` are skipped.
pub fn parse_csv_matrix(text: &str) -> Result<CostMatrix, SequenceError> {
    let mut rows = Vec::new();
    for (k, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let row: Result<Vec<f64>, _> = line
            .split(|c: char| c == ',' || c == ';' || c.is_whitespace())
            .filter(|t| !t.is_empty())
            .map(|t| {
                t.parse::<f64>().map_err(|_| SequenceError::Parse {
                    line: k + 1,
                    message: format!("'{t}' is not a number"),
                })
            })
            .collect();
        rows.push(row?);
    }
    CostMatrix::from_rows(&rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_round_trip() {
        let m = parse_csv_matrix("0,1,2\n1,0,3\n# comment\n2,3,0\n").unwrap();
        assert_eq!(m.n(), 3);
        assert_eq!(m.get(2, 1), 3.0);
        assert_eq!(m.tour_length(&[0, 1, 2]), 6.0);
    }

    #[test]
    fn csv_rejects_text_and_ragged_rows() {
        assert!(matches!(
            parse_csv_matrix("0,x\n1,0"),
            Err(SequenceError::Parse { line: 1, .. })
        ));
        assert!(matches!(
            parse_csv_matrix("0,1\n1,0,2"),
            Err(SequenceError::NotSquare {
                row: 1,
                len: 3,
                expected: 2
            })
        ));
    }
}
