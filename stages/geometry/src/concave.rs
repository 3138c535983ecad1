//! Parametric concave parts: a block on the grid of `cell_mm` squares whose
//! height per cell is shaped by features (channels, pockets, ribs, bosses,
//! through-holes), meshed as a closed solid: a top face per cell, a bottom
//! face at z = 0 and walls wherever neighbouring cells differ in height.
//! Every wall is split at each height present at its two vertical edges, so
//! neighbouring faces share whole edges (no T-junctions) and the mesh is
//! closed and consistently oriented (outward normals) unless four cells
//! around one grid corner alternate above and below a height, which
//! rectangles and disks wider than a cell do not produce. Units: mm, the
//! part frame has its origin at the block's lower corner, z up.

use std::collections::HashMap;

use nalgebra::Point3;
use serde::{Deserialize, Serialize};

use crate::stl::TriangleMesh;

/// One shaping feature, applied in order to the cell heights (mm, absolute heights above the block's bottom).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Feature {
    /// A slot over the whole length (along x), open at both ends: a U-channel.
    Channel {
        /// Centre of the slot across the block (y), mm.
        centre_y_mm: f64,
        /// Slot width, mm.
        width_mm: f64,
        /// Floor height, mm.
        floor_mm: f64,
    },
    /// A rectangular blind pocket.
    Pocket {
        /// Centre (x, y), mm.
        centre_mm: [f64; 2],
        /// Size (x, y), mm.
        size_mm: [f64; 2],
        /// Floor height, mm.
        floor_mm: f64,
    },
    /// A rectangular rib standing up to `top_mm`.
    Rib {
        /// Centre (x, y), mm.
        centre_mm: [f64; 2],
        /// Size (x, y), mm.
        size_mm: [f64; 2],
        /// Top height, mm.
        top_mm: f64,
    },
    /// A round boss standing up to `top_mm`.
    Boss {
        /// Centre (x, y), mm.
        centre_mm: [f64; 2],
        /// Radius, mm.
        radius_mm: f64,
        /// Top height, mm.
        top_mm: f64,
    },
    /// A round hole through the whole block.
    Hole {
        /// Centre (x, y), mm.
        centre_mm: [f64; 2],
        /// Radius, mm.
        radius_mm: f64,
    },
}

/// A concave part: block size, grid and features.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ConcavePart {
    /// Block length (x), mm.
    pub length_mm: f64,
    /// Block width (y), mm.
    pub width_mm: f64,
    /// Block height before features, mm.
    pub height_mm: f64,
    /// Grid cell size, mm (smaller: more triangles; 4 triangles per cell plus the walls).
    pub cell_mm: f64,
    /// Features, applied in order.
    pub features: Vec<Feature>,
}

impl ConcavePart {
    /// Cells along x and y.
    pub fn grid(&self) -> (usize, usize) {
        let n = |l: f64| (l / self.cell_mm).round().max(1.0) as usize;
        (n(self.length_mm), n(self.width_mm))
    }

    /// Height of every cell (mm, 0 = no material), row-major in x.
    pub fn heights(&self) -> Vec<f64> {
        let (nx, ny) = self.grid();
        let mut h = vec![self.height_mm; nx * ny];
        let c = self.cell_mm;
        for f in &self.features {
            for j in 0..ny {
                for i in 0..nx {
                    let (x, y) = ((i as f64 + 0.5) * c, (j as f64 + 0.5) * c);
                    let in_rect = |centre: &[f64; 2], size: &[f64; 2]| {
                        (x - centre[0]).abs() <= 0.5 * size[0] && (y - centre[1]).abs() <= 0.5 * size[1]
                    };
                    let in_disk = |centre: &[f64; 2], r: f64| (x - centre[0]).hypot(y - centre[1]) <= r;
                    let v = &mut h[j * nx + i];
                    match f {
                        Feature::Channel {
                            centre_y_mm,
                            width_mm,
                            floor_mm,
                        } if (y - centre_y_mm).abs() <= 0.5 * width_mm => *v = v.min(*floor_mm),
                        Feature::Pocket {
                            centre_mm,
                            size_mm,
                            floor_mm,
                        } if in_rect(centre_mm, size_mm) => *v = v.min(*floor_mm),
                        Feature::Rib {
                            centre_mm,
                            size_mm,
                            top_mm,
                        } if in_rect(centre_mm, size_mm) => *v = v.max(*top_mm),
                        Feature::Boss {
                            centre_mm,
                            radius_mm,
                            top_mm,
                        } if in_disk(centre_mm, *radius_mm) => *v = v.max(*top_mm),
                        Feature::Hole { centre_mm, radius_mm } if in_disk(centre_mm, *radius_mm) => *v = 0.0,
                        _ => {}
                    }
                }
            }
        }
        h
    }

    /// The closed triangle mesh of the part (mm, part frame).
    pub fn mesh(&self) -> TriangleMesh {
        let (nx, ny) = self.grid();
        let h = self.heights();
        let c = self.cell_mm;
        let height = |i: isize, j: isize| -> f64 {
            if i < 0 || j < 0 || i >= nx as isize || j >= ny as isize {
                0.0
            } else {
                h[j as usize * nx + i as usize]
            }
        };
        // Heights present at each grid corner (the four cells around it, and 0).
        let corner_levels = |i: isize, j: isize| -> Vec<f64> {
            let mut l = vec![
                0.0,
                height(i - 1, j - 1),
                height(i, j - 1),
                height(i - 1, j),
                height(i, j),
            ];
            l.sort_by(f64::total_cmp);
            l.dedup();
            l
        };
        let mut b = Builder::default();
        for j in 0..ny as isize {
            for i in 0..nx as isize {
                let z = height(i, j);
                if z <= 0.0 {
                    continue;
                }
                let corner = |di: isize, dj: isize, z: f64| [i + di, j + dj, (z * 1e6).round() as isize];
                b.quad([corner(0, 0, z), corner(1, 0, z), corner(1, 1, z), corner(0, 1, z)], c);
                b.quad(
                    [
                        corner(0, 0, 0.0),
                        corner(0, 1, 0.0),
                        corner(1, 1, 0.0),
                        corner(1, 0, 0.0),
                    ],
                    c,
                );
                // Walls towards the four neighbours that are lower, seen from outside (the neighbour's side).
                for (di, dj) in [(1isize, 0isize), (-1, 0), (0, 1), (0, -1)] {
                    let low = height(i + di, j + dj);
                    if low >= z {
                        continue;
                    }
                    // The wall's two vertical edges, ordered so the wall faces the neighbour.
                    let (p, q) = match (di, dj) {
                        (1, 0) => ((i + 1, j), (i + 1, j + 1)),
                        (-1, 0) => ((i, j + 1), (i, j)),
                        (0, 1) => ((i + 1, j + 1), (i, j + 1)),
                        _ => ((i, j), (i + 1, j)),
                    };
                    let chain = |(ci, cj): (isize, isize)| -> Vec<[isize; 3]> {
                        corner_levels(ci, cj)
                            .into_iter()
                            .filter(|l| *l >= low && *l <= z)
                            .map(|l| [ci, cj, (l * 1e6).round() as isize])
                            .collect()
                    };
                    b.zipper(&chain(p), &chain(q), c);
                }
            }
        }
        b.finish()
    }
}

/// Vertices keyed by grid corner and height (um), so shared corners are one vertex.
#[derive(Default)]
struct Builder {
    index: HashMap<[isize; 3], u32>,
    vertices: Vec<Point3<f64>>,
    triangles: Vec<[u32; 3]>,
}

impl Builder {
    fn vertex(&mut self, k: [isize; 3], cell: f64) -> u32 {
        let n = self.vertices.len() as u32;
        *self.index.entry(k).or_insert_with(|| {
            self.vertices
                .push(Point3::new(k[0] as f64 * cell, k[1] as f64 * cell, k[2] as f64 * 1e-6));
            n
        })
    }
    /// A quad, counter-clockwise seen from outside.
    fn quad(&mut self, k: [[isize; 3]; 4], cell: f64) {
        let v = k.map(|k| self.vertex(k, cell));
        self.triangles.push([v[0], v[1], v[2]]);
        self.triangles.push([v[0], v[2], v[3]]);
    }
    /// A vertical wall between edge `p` (left, seen from outside) and edge
    /// `q` (right), each a chain of vertices from bottom to top.
    fn zipper(&mut self, p: &[[isize; 3]], q: &[[isize; 3]], cell: f64) {
        let p: Vec<u32> = p.iter().map(|k| self.vertex(*k, cell)).collect();
        let q: Vec<u32> = q.iter().map(|k| self.vertex(*k, cell)).collect();
        let (mut a, mut b) = (0, 0);
        // Advance the chain whose next vertex is lower; each step closes one triangle.
        while a + 1 < p.len() || b + 1 < q.len() {
            let za = p.get(a + 1).map(|&v| self.vertices[v as usize].z);
            let zb = q.get(b + 1).map(|&v| self.vertices[v as usize].z);
            let take_p = match (za, zb) {
                (Some(x), Some(y)) => x <= y,
                (Some(_), None) => true,
                _ => false,
            };
            if take_p {
                self.triangles.push([p[a], q[b], p[a + 1]]);
                a += 1;
            } else {
                self.triangles.push([p[a], q[b], q[b + 1]]);
                b += 1;
            }
        }
    }
    fn finish(self) -> TriangleMesh {
        TriangleMesh {
            vertices: self.vertices,
            triangles: self.triangles,
        }
    }
}
