//! The fast capsule-vs-plane test of thesis App. A.1 in its matrix form
//! (eq. 65, L = V P): every plane of every obstacle evaluated at both end
//! points of every capsule. A capsule is clear of a convex obstacle when
//! both end points satisfy `l < -R` for one of its planes. Data is laid out
//! as structure-of-arrays so the inner loop over capsules is a straight f64
//! loop the compiler vectorises. The test is conservative: a box can be
//! reported as a candidate when only its edge region is near; the caller
//! then asks the exact query (parry3d) about that pair only.

use nalgebra::Isometry3;

use crate::capsule::Capsule;
use crate::model::RobotModel;
use crate::obstacle::{Obstacle, Scene};

/// All planes of a scene, structure-of-arrays, grouped by obstacle.
#[derive(Debug, Clone, Default)]
pub struct PlaneSet {
    a: Vec<f64>,
    b: Vec<f64>,
    c: Vec<f64>,
    l: Vec<f64>,
    groups: Vec<(usize, usize)>,
}

impl PlaneSet {
    /// Planes of every obstacle of the scene (six per box or mesh OBB, one per half-space).
    pub fn from_scene(scene: &Scene) -> Self {
        let mut s = PlaneSet::default();
        for o in &scene.obstacles {
            s.push_obstacle(o);
        }
        s
    }
    fn push_obstacle(&mut self, o: &Obstacle) {
        let start = self.a.len();
        for p in o.planes() {
            let p = p.normalized().unwrap_or(p);
            self.a.push(p.a);
            self.b.push(p.b);
            self.c.push(p.c);
            self.l.push(p.lambda_m);
        }
        self.groups.push((start, self.a.len() - start));
    }
    /// Number of obstacles.
    pub fn obstacles(&self) -> usize {
        self.groups.len()
    }
    /// Number of planes.
    pub fn planes(&self) -> usize {
        self.a.len()
    }
}

/// Capsules in world coordinates, structure-of-arrays.
#[derive(Debug, Clone, Default)]
pub struct CapsuleSoa {
    ax: Vec<f64>,
    ay: Vec<f64>,
    az: Vec<f64>,
    bx: Vec<f64>,
    by: Vec<f64>,
    bz: Vec<f64>,
    r: Vec<f64>,
}

impl CapsuleSoa {
    /// Empty set with room for `n` capsules.
    pub fn with_capacity(n: usize) -> Self {
        let v = || Vec::with_capacity(n);
        CapsuleSoa {
            ax: v(),
            ay: v(),
            az: v(),
            bx: v(),
            by: v(),
            bz: v(),
            r: v(),
        }
    }
    /// Appends a capsule grown by `margin_m`.
    pub fn push(&mut self, c: &Capsule, margin_m: f64) {
        self.ax.push(c.a.x);
        self.ay.push(c.a.y);
        self.az.push(c.a.z);
        self.bx.push(c.b.x);
        self.by.push(c.b.y);
        self.bz.push(c.b.z);
        self.r.push(c.radius_m + margin_m);
    }
    /// Appends the world capsules of configuration `q` (FK into the reused `links` buffer).
    ///
    /// The caller guarantees `q` has the model's length and is finite (see [`RobotModel::check_joints`]).
    pub fn push_configuration(
        &mut self,
        model: &RobotModel,
        q: &[f64],
        links: &mut Vec<Isometry3<f64>>,
        margin_m: f64,
    ) {
        crate::fk::links_into(model, q, links);
        let mut cached: Option<(usize, nalgebra::Matrix3<f64>)> = None;
        for c in model.capsules() {
            let iso = &links[c.link.0];
            // Capsules of one link are contiguous in shipped models: convert its rotation once.
            let m = match cached {
                Some((link, m)) if link == c.link.0 => m,
                _ => {
                    let m = *iso.rotation.to_rotation_matrix().matrix();
                    cached = Some((c.link.0, m));
                    m
                }
            };
            let t = iso.translation.vector;
            let a = m * c.capsule.a.coords + t;
            let b = m * c.capsule.b.coords + t;
            self.ax.push(a.x);
            self.ay.push(a.y);
            self.az.push(a.z);
            self.bx.push(b.x);
            self.by.push(b.y);
            self.bz.push(b.z);
            self.r.push(c.capsule.radius_m + margin_m);
        }
    }
    /// Removes all capsules (keeps the allocation).
    pub fn clear(&mut self) {
        for v in [
            &mut self.ax,
            &mut self.ay,
            &mut self.az,
            &mut self.bx,
            &mut self.by,
            &mut self.bz,
            &mut self.r,
        ] {
            v.clear();
        }
    }
    /// Number of capsules.
    pub fn len(&self) -> usize {
        self.r.len()
    }
    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.r.is_empty()
    }
}

/// Eq. 65 for all pairs: `out[o * m + k] = 1` when capsule k is NOT separated from obstacle o by any of its planes.
///
/// # Performance
/// 2 x (planes x capsules) fused plane evaluations, vectorised; no allocation when `out` and `scratch` are reused.
pub fn candidates(planes: &PlaneSet, caps: &CapsuleSoa, out: &mut Vec<u8>, scratch: &mut Vec<f64>) {
    let m = caps.len();
    out.clear();
    out.resize(planes.groups.len() * m, 0);
    scratch.clear();
    scratch.resize(m, 0.0);
    let (ax, ay, az) = (&caps.ax[..m], &caps.ay[..m], &caps.az[..m]);
    let (bx, by, bz, r) = (&caps.bx[..m], &caps.by[..m], &caps.bz[..m], &caps.r[..m]);
    for (g, &(start, len)) in planes.groups.iter().enumerate() {
        // margin[k] = min over planes of (max(l_a, l_b) + R): negative means one plane separates.
        // Capsules go in blocks that stay in L1 while all planes of the obstacle pass over them.
        let margin = &mut scratch[..m];
        margin.fill(f64::INFINITY);
        const BLOCK: usize = 256;
        let mut s0 = 0;
        while s0 < m {
            let s1 = (s0 + BLOCK).min(m);
            let (ax, ay, az, bx, by, bz, r) = (
                &ax[s0..s1],
                &ay[s0..s1],
                &az[s0..s1],
                &bx[s0..s1],
                &by[s0..s1],
                &bz[s0..s1],
                &r[s0..s1],
            );
            let mg = &mut margin[s0..s1];
            for p in start..start + len {
                let (pa, pb, pc, pl) = (planes.a[p], planes.b[p], planes.c[p], planes.l[p]);
                for k in 0..mg.len() {
                    let la = pa * ax[k] + pb * ay[k] + pc * az[k] + pl;
                    let lb = pa * bx[k] + pb * by[k] + pc * bz[k] + pl;
                    mg[k] = mg[k].min(la.max(lb) + r[k]);
                }
            }
            s0 = s1;
        }
        let row = &mut out[g * m..(g + 1) * m];
        for k in 0..m {
            row[k] = (margin[k] >= 0.0) as u8;
        }
    }
}

/// Number of (capsule, obstacle) pairs the plane test cannot separate.
pub fn count_candidates(planes: &PlaneSet, caps: &CapsuleSoa, out: &mut Vec<u8>, scratch: &mut Vec<f64>) -> usize {
    candidates(planes, caps, out, scratch);
    out.iter().map(|v| *v as usize).sum()
}
