//! Parsers of the constraint lists the CLI accepts next to a cost matrix:
//! clusters (one line per cluster, node ids separated by commas or spaces)
//! and connections (one `i,j` pair per line, for `--forced` / `--forbidden`).
//! Blank lines and lines starting with `#` are skipped; `index_base` says
//! whether the file counts nodes from 0 or from 1 (as the thesis does).

use crate::error::SequenceError;
use crate::problem::Cluster;

fn ids(line: &str, k: usize, index_base: usize) -> Result<Vec<usize>, SequenceError> {
    line.split(|c: char| c == ',' || c == ';' || c == '-' || c.is_whitespace())
        .filter(|t| !t.is_empty())
        .map(|t| {
            let v: usize = t.parse().map_err(|_| SequenceError::Parse {
                line: k + 1,
                message: format!("'{t}' is not a node id"),
            })?;
            v.checked_sub(index_base).ok_or_else(|| SequenceError::Parse {
                line: k + 1,
                message: format!("node id {v} is below the first id {index_base}"),
            })
        })
        .collect()
}

fn content_lines(text: &str) -> impl Iterator<Item = (usize, &str)> {
    text.lines()
        .enumerate()
        .map(|(k, l)| (k, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'))
}

/// Parses clusters, one per line.
pub fn parse_clusters(text: &str, index_base: usize) -> Result<Vec<Cluster>, SequenceError> {
    content_lines(text)
        .map(|(k, l)| {
            Ok(Cluster {
                nodes: ids(l, k, index_base)?,
                tool: None,
            })
        })
        .collect()
}

/// Parses connections, one `i,j` pair per line.
pub fn parse_pairs(text: &str, index_base: usize) -> Result<Vec<(usize, usize)>, SequenceError> {
    content_lines(text)
        .map(|(k, l)| match ids(l, k, index_base)?.as_slice() {
            [a, b] => Ok((*a, *b)),
            other => Err(SequenceError::Parse {
                line: k + 1,
                message: format!("expected one pair 'i,j', found {} ids", other.len()),
            }),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_9_clusters_one_based() {
        let c = parse_clusters("# Table 9\n1,2,3,4\n5 6 7 8\n", 1).unwrap();
        assert_eq!(c[0].nodes, vec![0, 1, 2, 3]);
        assert_eq!(c[1].nodes, vec![4, 5, 6, 7]);
    }

    #[test]
    fn pairs_reject_triples_and_zero_in_one_based() {
        assert_eq!(parse_pairs("8,9\n20-22\n", 1).unwrap(), vec![(7, 8), (19, 21)]);
        assert!(matches!(
            parse_pairs("1,2,3", 0),
            Err(SequenceError::Parse { line: 1, .. })
        ));
        assert!(matches!(
            parse_pairs("0,2", 1),
            Err(SequenceError::Parse { line: 1, .. })
        ));
    }
}
