//! Forward kinematics of every body frame, the tool pose, and the geometric
//! Jacobian of the tool centre point (columns = joint twists in world
//! coordinates, linear part first).

use nalgebra::{Isometry3, Matrix6xX, Point3, Vector3};

use crate::error::ModelError;
use crate::plain::{Motion, PlainModel};

/// All frames of one configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct Fk {
    /// `world_from_body` for every body, indexed by [`crate::LinkId`].
    pub world_from_link: Vec<Isometry3<f64>>,
    /// World -> flange.
    pub world_from_flange: Isometry3<f64>,
    /// World -> tool centre point (tool z = spindle axis).
    pub world_from_tool: Isometry3<f64>,
}

/// Forward kinematics: every link frame and the tool pose.
///
/// # Performance
/// One isometry product per body (about 0.1 us for a 6R arm).
pub fn fk(model: &PlainModel, q: &[f64]) -> Result<Fk, ModelError> {
    model.check_joints(q)?;
    Ok(fk_unchecked(model, q))
}

/// [`fk`] without the joint-vector check (caller guarantees length and finiteness).
pub fn fk_unchecked(model: &PlainModel, q: &[f64]) -> Fk {
    let mut world_from_link = Vec::with_capacity(model.bodies.len());
    links_into(model, q, &mut world_from_link);
    let world_from_flange = world_from_link[model.flange];
    Fk {
        world_from_link,
        world_from_flange,
        world_from_tool: world_from_flange * model.flange_from_tool,
    }
}

/// Link frames into a reused buffer (no allocation in batch loops); length and finiteness of `q` unchecked.
pub fn links_into(model: &PlainModel, q: &[f64], world_from_link: &mut Vec<Isometry3<f64>>) {
    world_from_link.clear();
    let base_is_world = model.world_from_base == Isometry3::identity();
    for b in &model.bodies {
        let local = b.parent_from_body(q);
        world_from_link.push(match b.parent {
            Some(p) => world_from_link[p] * local,
            None if base_is_world => local,
            None => model.world_from_base * local,
        });
    }
}

/// Only the tool pose.
pub fn fk_tool(model: &PlainModel, q: &[f64]) -> Result<Isometry3<f64>, ModelError> {
    model.check_joints(q)?;
    Ok(fk_unchecked(model, q).world_from_tool)
}

/// Joint axis of a body: unit direction (world), a point on it, scale, joint index, prismatic flag.
pub(crate) type AxisInfo = (Vector3<f64>, Point3<f64>, f64, usize, bool);

/// Axis (unit, world) and a point on it, for each body that moves, at configuration `q`.
pub(crate) fn joint_axes(model: &PlainModel, fk: &Fk) -> Vec<Option<AxisInfo>> {
    model
        .bodies
        .iter()
        .map(|b| {
            let parent = match b.parent {
                Some(p) => fk.world_from_link[p],
                None => model.world_from_base,
            };
            let frame = parent * b.pre;
            match &b.motion {
                Motion::Fixed => None,
                Motion::Revolute { joint, axis, scale, .. } => Some((
                    frame.rotation * axis.into_inner(),
                    Point3::from(frame.translation.vector),
                    *scale,
                    *joint,
                    false,
                )),
                Motion::Prismatic { joint, axis, scale, .. } => Some((
                    frame.rotation * axis.into_inner(),
                    Point3::from(frame.translation.vector),
                    *scale,
                    *joint,
                    true,
                )),
            }
        })
        .collect()
}

/// Bodies on the path from the base to `body`, base first.
pub(crate) fn path_to(model: &PlainModel, body: usize) -> Vec<usize> {
    let mut path = vec![body];
    let mut k = body;
    while let Some(p) = model.bodies[k].parent {
        path.push(p);
        k = p;
    }
    path.reverse();
    path
}

/// Geometric Jacobian (6 x dof) of the tool centre point: rows vx vy vz wx wy wz (world).
pub fn jacobian(model: &PlainModel, q: &[f64]) -> Result<Matrix6xX<f64>, ModelError> {
    model.check_joints(q)?;
    let f = fk_unchecked(model, q);
    Ok(jacobian_at(
        model,
        &f,
        model.flange,
        &Point3::from(f.world_from_tool.translation.vector),
    ))
}

/// Jacobian of a point fixed to `body` (world coordinates), from an existing FK.
pub fn jacobian_at(model: &PlainModel, fk: &Fk, body: usize, point: &Point3<f64>) -> Matrix6xX<f64> {
    let mut jac = Matrix6xX::zeros(model.dof());
    let axes = joint_axes(model, fk);
    for k in path_to(model, body) {
        if let Some((w, o, scale, joint, prismatic)) = axes[k] {
            let (lin, ang) = if prismatic {
                (w * scale, Vector3::zeros())
            } else {
                (w.cross(&(point - o)) * scale, w * scale)
            };
            for r in 0..3 {
                jac[(r, joint)] += lin[r];
                jac[(r + 3, joint)] += ang[r];
            }
        }
    }
    jac
}
