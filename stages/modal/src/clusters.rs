//! Automatic choice of the physical poles of a stabilization diagram by
//! clustering, after Neu et al. (2017) and pyOMA2: the stable poles of all
//! orders are grouped by agglomerative clustering on a distance that adds
//! their relative frequency and damping differences and 1 - MAC of their
//! shapes, never joining two poles of one model order (close modes of one
//! order are different modes). A cluster is a physical mode when it is
//! stable over enough orders, persists once it has appeared, is not the
//! duplicate of a larger cluster, and its shape's enhanced FRF peaks near its
//! frequency under the complex mode indicator (CMIF over the channels).
//! Every cluster is reported with the reason it was kept or dropped.

use serde::{Deserialize, Serialize};

use crate::frf::C64;
use crate::lscf::{FrfMatrix, PoleStatus, SelectedPole, StabilizationDiagram};
use crate::lsfd::mac;

/// Parameters of the clustering and of the checks on each cluster.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct SelectionParams {
    /// Pole clustering: relative frequency difference that counts as one unit of distance.
    pub cluster_rel: f64,
    /// Pole clustering: relative damping difference that counts as one unit of distance.
    pub cluster_zeta_rel: f64,
    /// Pole clustering: 1 - MAC that counts as one unit of distance.
    pub cluster_mac: f64,
    /// A physical pole is stable in at least this many orders.
    pub min_stable_orders: usize,
    /// ... and in at least this fraction of the orders from its first stable appearance on.
    pub min_persistence: f64,
    /// Largest damping ratio accepted as physical.
    pub zeta_max: f64,
    /// Poles within this relative distance of a band edge are discarded.
    pub edge_rel: f64,
    /// A smaller cluster within this relative frequency of a kept one and with MAC above `duplicate_mac` is its duplicate.
    pub duplicate_rel: f64,
    /// MAC above which two clusters are one mode.
    pub duplicate_mac: f64,
}

impl Default for SelectionParams {
    fn default() -> Self {
        SelectionParams {
            cluster_rel: 0.01,
            cluster_zeta_rel: 0.5,
            cluster_mac: 0.3,
            min_stable_orders: 10,
            min_persistence: 0.5,
            zeta_max: 0.3,
            edge_rel: 0.01,
            duplicate_rel: 0.02,
            duplicate_mac: 0.9,
        }
    }
}

/// Why a cluster was kept or dropped.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum ClusterVerdict {
    /// A physical mode.
    Kept,
    /// Stable in too few orders.
    TooFewOrders,
    /// Appears, then is missing from too many higher orders.
    NotPersistent,
    /// Same frequency and shape as a larger kept cluster (its frequency, Hz).
    Duplicate(f64),
    /// Its shape's enhanced FRF has no peak near its frequency.
    NoIndicatorPeak,
    /// Replaced by the clusters of a narrow-band refit around it.
    Refitted,
}

impl ClusterVerdict {
    /// Human-readable reason, for tables.
    pub fn reason(&self, c: &PoleCluster, p: &SelectionParams) -> String {
        match self {
            ClusterVerdict::Kept => "physical: stable, persistent, confirmed by the mode indicator".into(),
            ClusterVerdict::TooFewOrders => {
                format!("stable in {} orders, fewer than {}", c.n_poles, p.min_stable_orders)
            }
            ClusterVerdict::NotPersistent => format!(
                "stable in {:.0} % of the orders after its first, below {:.0} %",
                100.0 * c.stability,
                100.0 * p.min_persistence
            ),
            ClusterVerdict::Duplicate(f) => format!("same frequency and shape as the kept cluster at {f:.3} Hz"),
            ClusterVerdict::NoIndicatorPeak => "no peak of its enhanced FRF near its frequency".into(),
            ClusterVerdict::Refitted => "overlaps a neighbour; replaced by a narrow-band refit".into(),
        }
    }
}

/// One cluster of stable poles.
#[derive(Debug, Clone, PartialEq)]
pub struct PoleCluster {
    /// Order and frequency (Hz) of every member pole, increasing order.
    pub points: Vec<(usize, f64)>,
    /// Representative frequency (median of the upper half of its orders), Hz.
    pub freq_hz: f64,
    /// Representative damping ratio, same members.
    pub zeta: f64,
    /// Number of orders with a member.
    pub n_poles: usize,
    /// Lowest and highest order with a member.
    pub orders: (usize, usize),
    /// Fraction of the orders from its first on in which it has a member.
    pub stability: f64,
    /// Mean MAC of the members with the cluster's mean shape.
    pub mac_mean: f64,
    /// Mean shape (phase-aligned members).
    pub shape: Vec<C64>,
    /// Enhanced FRF over CMIF at its peak near the cluster (share of the response along its shape); NaN if not checked.
    pub indicator: f64,
    /// Band the cluster was found in, Hz.
    pub band_hz: (f64, f64),
    /// Kept or why not.
    pub verdict: ClusterVerdict,
}

impl PoleCluster {
    /// The cluster as a selected pole.
    pub fn selected(&self) -> SelectedPole {
        SelectedPole {
            freq_hz: self.freq_hz,
            zeta: self.zeta,
            stability: self.stability,
            n_stable: self.n_poles,
        }
    }
}

struct Node {
    members: Vec<usize>,
    orders: Vec<u64>,
    freq: f64,
    zeta: f64,
    shape: Vec<C64>,
}

fn order_bits(order: usize, words: usize) -> Vec<u64> {
    let mut b = vec![0u64; words];
    b[order / 64] |= 1 << (order % 64);
    b
}

fn normalised(v: &[C64]) -> Vec<C64> {
    let n = v.iter().map(|x| x.norm_sqr()).sum::<f64>().sqrt();
    if n > 0.0 {
        v.iter().map(|x| x / n).collect()
    } else {
        v.to_vec()
    }
}

/// Adds `b` to the running sum `a`, rotated onto `a`'s phase.
fn add_aligned(a: &mut [C64], b: &[C64]) {
    let ip: C64 = a.iter().zip(b).map(|(x, y)| x.conj() * y).sum();
    let rot = if ip.norm() > 0.0 {
        ip.conj() / ip.norm()
    } else {
        C64::new(1.0, 0.0)
    };
    a.iter_mut().zip(b).for_each(|(x, y)| *x += y * rot);
}

/// Clusters the stable poles of `diagram` and judges each cluster; `h`
/// (the fitted FRFs) serves the mode-indicator check. Clusters come in
/// increasing frequency.
///
/// # Performance
/// Pairs are only formed between poles within a few frequency tolerances,
/// so the cost grows with stable poles x their neighbours (milliseconds for
/// 80 orders of 33 FRFs).
pub fn cluster_poles(diagram: &StabilizationDiagram, h: &FrfMatrix, p: &SelectionParams) -> Vec<PoleCluster> {
    let (lo, hi) = diagram.band_hz;
    let mut idx: Vec<usize> = (0..diagram.poles.len())
        .filter(|&i| {
            let q = &diagram.poles[i];
            q.status == PoleStatus::Stable
                && q.zeta < p.zeta_max
                && q.freq_hz > lo * (1.0 + p.edge_rel)
                && q.freq_hz < hi * (1.0 - p.edge_rel)
        })
        .collect();
    idx.sort_by(|&a, &b| diagram.poles[a].freq_hz.total_cmp(&diagram.poles[b].freq_hz));
    let words = diagram.orders.iter().max().map_or(1, |m| m / 64 + 1);
    let shapes: Vec<Vec<C64>> = idx.iter().map(|&i| normalised(&diagram.shapes[i])).collect();
    // Poly-reference numerators are not shapes (they carry the participation
    // of each order's own eigenvector): cluster those by frequency and damping.
    let shaped = diagram.n_references == 1;
    let dist = |fa: f64, za: f64, sa: &[C64], fb: f64, zb: f64, sb: &[C64]| {
        (fa - fb).abs() / (p.cluster_rel * fa.max(fb))
            + (za - zb).abs() / (p.cluster_zeta_rel * za.max(zb))
            + if shaped {
                (1.0 - mac(sa, sb)) / p.cluster_mac
            } else {
                0.0
            }
    };
    // Candidate links: pole pairs of different orders within one distance unit, closest first.
    let mut edges: Vec<(f64, usize, usize)> = Vec::new();
    for a in 0..idx.len() {
        let pa = &diagram.poles[idx[a]];
        for b in a + 1..idx.len() {
            let pb = &diagram.poles[idx[b]];
            if pb.freq_hz - pa.freq_hz > p.cluster_rel * pb.freq_hz {
                break;
            }
            if pa.order == pb.order {
                continue;
            }
            let d = dist(pa.freq_hz, pa.zeta, &shapes[a], pb.freq_hz, pb.zeta, &shapes[b]);
            if d <= 1.0 {
                edges.push((d, a, b));
            }
        }
    }
    edges.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)).then(x.2.cmp(&y.2)));
    let mut nodes: Vec<Option<Node>> = idx
        .iter()
        .zip(&shapes)
        .map(|(&i, s)| {
            let q = &diagram.poles[i];
            Some(Node {
                members: vec![i],
                orders: order_bits(q.order, words),
                freq: q.freq_hz,
                zeta: q.zeta,
                shape: s.clone(),
            })
        })
        .collect();
    let mut root: Vec<usize> = (0..idx.len()).collect();
    fn find(root: &mut [usize], mut i: usize) -> usize {
        while root[i] != i {
            root[i] = root[root[i]];
            i = root[i];
        }
        i
    }
    // Agglomeration: join two clusters when they share no order and their
    // centroids (mean frequency, damping and shape) are within one unit.
    for (_, a, b) in edges {
        let (ra, rb) = (find(&mut root, a), find(&mut root, b));
        if ra == rb {
            continue;
        }
        let (Some(na), Some(nb)) = (&nodes[ra], &nodes[rb]) else {
            continue;
        };
        if na.orders.iter().zip(&nb.orders).any(|(x, y)| x & y != 0) {
            continue;
        }
        let d = dist(
            na.freq,
            na.zeta,
            &normalised(&na.shape),
            nb.freq,
            nb.zeta,
            &normalised(&nb.shape),
        );
        if d > 1.0 {
            continue;
        }
        let nb = nodes[rb].take().expect("root node present");
        let na = nodes[ra].as_mut().expect("root node present");
        let (wa, wb) = (na.members.len() as f64, nb.members.len() as f64);
        na.freq = (na.freq * wa + nb.freq * wb) / (wa + wb);
        na.zeta = (na.zeta * wa + nb.zeta * wb) / (wa + wb);
        add_aligned(&mut na.shape, &nb.shape);
        na.members.extend(nb.members);
        na.orders.iter_mut().zip(&nb.orders).for_each(|(x, y)| *x |= y);
        root[rb] = ra;
    }
    let mut clusters: Vec<PoleCluster> = nodes.into_iter().flatten().map(|n| summarise(diagram, n)).collect();
    clusters.sort_by(|a, b| a.freq_hz.total_cmp(&b.freq_hz));
    judge(&mut clusters, h, p, shaped);
    clusters
}

fn summarise(diagram: &StabilizationDiagram, n: Node) -> PoleCluster {
    let mut members = n.members;
    members.sort_by_key(|&i| diagram.poles[i].order);
    let first = diagram.poles[members[0]].order;
    let last = diagram.poles[*members.last().expect("clusters are never empty")].order;
    let possible = diagram.orders.iter().filter(|&&o| o >= first).count().max(1);
    let upper = &members[members.len() / 2..];
    let shape = normalised(&n.shape);
    let mac_mean = members.iter().map(|&i| mac(&diagram.shapes[i], &shape)).sum::<f64>() / members.len() as f64;
    PoleCluster {
        freq_hz: median(upper.iter().map(|&i| diagram.poles[i].freq_hz).collect()),
        zeta: median(upper.iter().map(|&i| diagram.poles[i].zeta).collect()),
        n_poles: members.len(),
        orders: (first, last),
        stability: members.len() as f64 / possible as f64,
        mac_mean,
        shape,
        indicator: f64::NAN,
        band_hz: diagram.band_hz,
        points: members
            .iter()
            .map(|&i| (diagram.poles[i].order, diagram.poles[i].freq_hz))
            .collect(),
        verdict: ClusterVerdict::Kept,
    }
}

/// Applies the checks, largest clusters first so duplicates point at the kept one.
fn judge(clusters: &mut [PoleCluster], h: &FrfMatrix, p: &SelectionParams, shaped: bool) {
    let mut by_size: Vec<usize> = (0..clusters.len()).collect();
    by_size.sort_by(|&a, &b| clusters[b].n_poles.cmp(&clusters[a].n_poles).then(a.cmp(&b)));
    let mut kept: Vec<usize> = Vec::new();
    for &c in &by_size {
        let verdict = if clusters[c].n_poles < p.min_stable_orders {
            ClusterVerdict::TooFewOrders
        } else if clusters[c].stability < p.min_persistence {
            ClusterVerdict::NotPersistent
        } else if let Some(&k) = kept.iter().find(|&&k| {
            (clusters[k].freq_hz - clusters[c].freq_hz).abs() <= p.duplicate_rel * clusters[k].freq_hz
                && (!shaped || mac(&clusters[k].shape, &clusters[c].shape) >= p.duplicate_mac)
        }) {
            ClusterVerdict::Duplicate(clusters[k].freq_hz)
        } else {
            if shaped {
                clusters[c].indicator = indicator_peak(h, &clusters[c]);
            }
            if shaped && clusters[c].indicator.is_nan() {
                ClusterVerdict::NoIndicatorPeak
            } else {
                kept.push(c);
                ClusterVerdict::Kept
            }
        };
        clusters[c].verdict = verdict;
    }
}

/// The enhanced FRF of the cluster's shape, |phi^H H(w)|, divided by the
/// CMIF (largest singular value of H(w) over the channels) at its local
/// maximum within max(2 lines, zeta f) of the cluster frequency; NaN when it
/// has no local maximum there.
fn indicator_peak(h: &FrfMatrix, c: &PoleCluster) -> f64 {
    let f = &h.freq_hz;
    if f.len() < 3 {
        return f64::NAN;
    }
    let df = (f[f.len() - 1] - f[0]) / (f.len() - 1) as f64;
    let half = (2.0 * df).max(c.zeta * c.freq_hz);
    let k0 = f.partition_point(|&x| x < c.freq_hz - half).max(1);
    let k1 = f.partition_point(|&x| x <= c.freq_hz + half).min(f.len() - 1);
    let enhanced = |k: usize| -> f64 {
        let mut v = C64::new(0.0, 0.0);
        let mut s = 0usize;
        for row in &h.rows {
            for hr in row {
                v += c.shape[s].conj() * hr[k];
                s += 1;
            }
        }
        v.norm()
    };
    let mut best: Option<(usize, f64)> = None;
    for k in k0..k1 {
        let e = enhanced(k);
        if e >= enhanced(k - 1) && e >= enhanced(k + 1) && best.is_none_or(|(_, b)| e > b) {
            best = Some((k, e));
        }
    }
    best.map_or(f64::NAN, |(k, e)| e / cmif(h, k).max(f64::MIN_POSITIVE))
}

/// Largest singular value of the outputs x references FRF matrix at line `k`.
pub fn cmif(h: &FrfMatrix, k: usize) -> f64 {
    let m = h.n_references;
    let a = nalgebra::DMatrix::<C64>::from_fn(h.rows.len(), m, |o, i| h.rows[o][i][k]);
    if m == 1 {
        return a.norm();
    }
    a.singular_values().iter().copied().fold(0.0, f64::max)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// The kept clusters of [`cluster_poles`] as selected poles, increasing frequency.
pub fn select_poles(diagram: &StabilizationDiagram, h: &FrfMatrix, p: &SelectionParams) -> Vec<SelectedPole> {
    cluster_poles(diagram, h, p)
        .iter()
        .filter(|c| c.verdict == ClusterVerdict::Kept)
        .map(PoleCluster::selected)
        .collect()
}
