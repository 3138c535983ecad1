//! Planes and oriented boxes: the primitive shapes that obstacles
//! ([`crate::obstacle`]) are built from and the exact phase ([`crate::exact`])
//! places, kept in a leaf module so neither imports the other for them.

use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, SymmetricEigen, Translation3, UnitQuaternion, Vector3};
use serde::Serialize;

use crate::error::ObstacleError;

/// A plane `a x + b y + c z + lambda_m = 0`; the inside is where the left side is >= 0.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Plane {
    /// Normal x (unit normal after [`Plane::normalized`]).
    pub a: f64,
    /// Normal y.
    pub b: f64,
    /// Normal z.
    pub c: f64,
    /// Offset (m).
    pub lambda_m: f64,
}

impl Plane {
    /// A plane from normal components and offset.
    pub fn new(a: f64, b: f64, c: f64, lambda_m: f64) -> Self {
        Plane { a, b, c, lambda_m }
    }
    /// Normal vector (a, b, c).
    pub fn normal(&self) -> Vector3<f64> {
        Vector3::new(self.a, self.b, self.c)
    }
    /// Signed value `a x + b y + c z + lambda` (a distance when the normal is unit).
    pub fn eval(&self, p: &Point3<f64>) -> f64 {
        self.a * p.x + self.b * p.y + self.c * p.z + self.lambda_m
    }
    /// Same plane with a unit normal; `None` if the normal is zero or not finite.
    pub fn normalized(&self) -> Option<Plane> {
        let n = self.normal().norm();
        if n.is_nan() || n <= 1e-300 || !n.is_finite() || !self.lambda_m.is_finite() {
            return None;
        }
        Some(Plane {
            a: self.a / n,
            b: self.b / n,
            c: self.c / n,
            lambda_m: self.lambda_m / n,
        })
    }
}

/// Oriented bounding box.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Obb {
    /// Centre (world) (m).
    pub centre: Point3<f64>,
    /// Half-extents along the box axes (m).
    pub half_extents_m: Vector3<f64>,
    /// World from box axes.
    pub rotation: UnitQuaternion<f64>,
}

impl Obb {
    /// A box from centre, half-extents and rotation.
    pub fn new(
        centre: Point3<f64>,
        half_extents_m: Vector3<f64>,
        rotation: UnitQuaternion<f64>,
    ) -> Result<Self, ObstacleError> {
        for axis in 0..3 {
            let value = half_extents_m[axis];
            if value.is_nan() || value < 0.0 || !value.is_finite() {
                return Err(ObstacleError::BadExtent { axis, value });
            }
        }
        Ok(Obb {
            centre,
            half_extents_m,
            rotation,
        })
    }
    /// Axis-aligned box between two corners (m).
    pub fn from_aabb(min: Point3<f64>, max: Point3<f64>) -> Result<Self, ObstacleError> {
        Obb::new(
            nalgebra::center(&min, &max),
            (max - min) * 0.5,
            UnitQuaternion::identity(),
        )
    }
    /// World from box frame.
    pub fn world_from_box(&self) -> Isometry3<f64> {
        Isometry3::from_parts(Translation3::from(self.centre.coords), self.rotation)
    }
    /// The six planes of eq. 63, unit normals pointing inside: order +x, -x, +y, -y, +z, -z faces.
    pub fn planes(&self) -> [Plane; 6] {
        let r = self.rotation.to_rotation_matrix();
        let mut out = [Plane::new(0.0, 0.0, 1.0, 0.0); 6];
        for k in 0..3 {
            let axis = r.matrix().column(k).into_owned();
            let c = axis.dot(&self.centre.coords);
            let h = self.half_extents_m[k];
            // Face at +h: inside means axis . x <= c + h, i.e. -axis . x + (c + h) >= 0.
            out[2 * k] = Plane::new(-axis.x, -axis.y, -axis.z, c + h);
            out[2 * k + 1] = Plane::new(axis.x, axis.y, axis.z, h - c);
        }
        out
    }
    /// A box from six planes (any order, any normal scale); errors name the plane at fault.
    pub fn from_planes(planes: &[Plane; 6]) -> Result<Self, ObstacleError> {
        let mut unit = [Plane::new(0.0, 0.0, 1.0, 0.0); 6];
        for (i, pl) in planes.iter().enumerate() {
            unit[i] = pl.normalized().ok_or(ObstacleError::BadPlane { index: i })?;
        }
        let mut used = [false; 6];
        let mut pairs: Vec<(usize, usize)> = Vec::with_capacity(3);
        for i in 0..6 {
            if used[i] {
                continue;
            }
            let partner = (0..6).find(|&j| j != i && !used[j] && unit[i].normal().dot(&unit[j].normal()) < -1.0 + 1e-9);
            let Some(j) = partner else {
                return Err(ObstacleError::NotABox { index: i });
            };
            used[i] = true;
            used[j] = true;
            pairs.push((i, j));
        }
        let axes: Vec<Vector3<f64>> = pairs.iter().map(|(i, _)| unit[*i].normal()).collect();
        for (k, (i, _)) in pairs.iter().enumerate() {
            for m in (k + 1)..3 {
                if axes[k].dot(&axes[m]).abs() > 1e-9 {
                    return Err(ObstacleError::NotABox { index: *i });
                }
            }
        }
        let mut cols = [Vector3::zeros(); 3];
        let mut mids = Vector3::zeros();
        let mut half = Vector3::zeros();
        for (k, (i, j)) in pairs.iter().enumerate() {
            // n . x >= -lambda_i and n . x <= lambda_j (plane j has normal -n).
            let (lo, hi) = (-unit[*i].lambda_m, unit[*j].lambda_m);
            let width_m = hi - lo;
            if width_m < 0.0 {
                return Err(ObstacleError::EmptySlab {
                    first: *i,
                    second: *j,
                    width_m,
                });
            }
            cols[k] = axes[k];
            mids[k] = 0.5 * (lo + hi);
            half[k] = 0.5 * width_m;
        }
        if cols[0].cross(&cols[1]).dot(&cols[2]) < 0.0 {
            cols[2] = -cols[2];
            mids[2] = -mids[2];
        }
        let m = Matrix3::from_columns(&cols);
        let centre = Point3::from(m * mids);
        let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(m));
        Obb::new(centre, half, rotation)
    }
    /// The box of a point set, the one way every caller boxes a mesh: the
    /// smaller by volume of the axis-aligned box and the principal-axis box
    /// (covariance eigenvectors, extents from projections). Axis-aligned
    /// parts keep their tight box; a part rotated in the world gets its own axes.
    pub fn fit(points: &[Point3<f64>]) -> Option<Obb> {
        let aabb = Obb::aabb_of(points)?;
        let pca = Obb::principal_of(points)?;
        let volume = |b: &Obb| b.half_extents_m.iter().product::<f64>();
        Some(if volume(&pca) < volume(&aabb) { pca } else { aabb })
    }
    fn aabb_of(points: &[Point3<f64>]) -> Option<Obb> {
        let first = points.first()?;
        let (mut lo, mut hi) = (first.coords, first.coords);
        for p in points {
            lo = lo.inf(&p.coords);
            hi = hi.sup(&p.coords);
        }
        Obb::from_aabb(Point3::from(lo), Point3::from(hi)).ok()
    }
    fn principal_of(points: &[Point3<f64>]) -> Option<Obb> {
        if points.is_empty() {
            return None;
        }
        let n = points.len() as f64;
        let mean = points.iter().fold(Vector3::zeros(), |s, p| s + p.coords) / n;
        let mut cov = Matrix3::zeros();
        for p in points {
            let d = p.coords - mean;
            cov += d * d.transpose();
        }
        let eig = SymmetricEigen::new(cov / n);
        let mut cols = [Vector3::zeros(); 3];
        for (k, col) in cols.iter_mut().enumerate() {
            *col = eig.eigenvectors.column(k).normalize();
        }
        if cols[0].cross(&cols[1]).dot(&cols[2]) < 0.0 {
            cols[2] = -cols[2];
        }
        let m = Matrix3::from_columns(&cols);
        let mut lo = Vector3::repeat(f64::INFINITY);
        let mut hi = Vector3::repeat(f64::NEG_INFINITY);
        for p in points {
            let l = m.transpose() * p.coords;
            lo = lo.inf(&l);
            hi = hi.sup(&l);
        }
        let centre = Point3::from(m * ((lo + hi) * 0.5));
        let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(m));
        Obb::new(centre, (hi - lo) * 0.5, rotation).ok()
    }
    /// The eight corners (world).
    pub fn corners(&self) -> [Point3<f64>; 8] {
        let h = self.half_extents_m;
        std::array::from_fn(|s| {
            let sign = |bit: usize| if s & (1 << bit) == 0 { -1.0 } else { 1.0 };
            self.centre + self.rotation * Vector3::new(sign(0) * h.x, sign(1) * h.y, sign(2) * h.z)
        })
    }
}
