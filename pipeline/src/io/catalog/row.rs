//! One row of a catalog table read field by field into part data.

use super::Table;
use crate::error::{StageError, StageResult};
use arrow::array::{Array, ArrayRef, Float64Array, ListArray, StringArray};
use arrow::datatypes::DataType;
use serde::de::DeserializeOwned;
use spindle_motion::catalog::{Obstacle, ObstacleRole, PartTool, PoseSpec, Shape, Task, TaskId, TaskPath};

/// One row of a catalog table, read field by field with errors naming the
/// table file, the row (1-based) and the field.
pub(super) struct Row<'a> {
    pub(super) table: &'a Table,
    pub(super) row: usize,
}

impl Row<'_> {
    fn err(&self, field: &str, message: impl std::fmt::Display) -> StageError {
        let row = self.row as u64 + 1;
        let file = &self.table.origin;
        StageError::input(format!("{file}: row {row}: field '{field}': {message}"))
            .file(file)
            .row(row)
            .field(field)
    }

    fn column(&self, name: &str) -> &ArrayRef {
        self.table
            .batch
            .column_by_name(name)
            .expect("catalog tables are conformed to their definition")
    }

    pub(super) fn opt_str(&self, name: &str) -> Option<&str> {
        let c = self.column(name).as_any().downcast_ref::<StringArray>()?;
        (!c.is_null(self.row)).then(|| c.value(self.row))
    }

    pub(super) fn str(&self, name: &str) -> StageResult<&str> {
        self.opt_str(name).ok_or_else(|| self.err(name, "is empty"))
    }

    fn f64(&self, name: &str) -> Option<f64> {
        let c = self.column(name).as_any().downcast_ref::<Float64Array>()?;
        (!c.is_null(self.row)).then(|| c.value(self.row))
    }

    pub(super) fn list(&self, name: &str) -> Option<Vec<f64>> {
        let c = self.column(name).as_any().downcast_ref::<ListArray>()?;
        if c.is_null(self.row) {
            return None;
        }
        let values = c.value(self.row);
        let values = values.as_any().downcast_ref::<Float64Array>()?;
        Some(values.iter().map(|v| v.unwrap_or(f64::NAN)).collect())
    }

    /// Three columns given together or not at all.
    fn triple(&self, names: [&str; 3]) -> StageResult<Option<[f64; 3]>> {
        match names.map(|n| self.f64(n)) {
            [Some(x), Some(y), Some(z)] => Ok(Some([x, y, z])),
            [None, None, None] => Ok(None),
            values => {
                let empty = names[values.iter().position(Option::is_none).unwrap_or(0)];
                Err(self.err(empty, format!("is empty; give all of {} or none", names.join(", "))))
            }
        }
    }

    /// A snake_case enum value (role, kind) by its name.
    pub(super) fn name<T: DeserializeOwned>(&self, field: &str) -> StageResult<T> {
        let s = self.str(field)?;
        serde_json::from_value(serde_json::Value::String(s.to_string()))
            .map_err(|e| self.err(field, e.to_string().split(" at line").next().unwrap_or_default()))
    }

    /// Rotation as Cardan angles (three columns) or a matrix (9 values row by row).
    #[allow(clippy::type_complexity)]
    fn rotation(&self, rpy: [&str; 3], matrix: &str) -> StageResult<(Option<[f64; 3]>, Option<[[f64; 3]; 3]>)> {
        let angles = self.triple(rpy)?;
        let rotation = match self.list(matrix) {
            None => None,
            Some(v) if v.len() == 9 => Some([[v[0], v[1], v[2]], [v[3], v[4], v[5]], [v[6], v[7], v[8]]]),
            Some(v) => return Err(self.err(matrix, format!("has {} values, expected 9 (3 rows of 3)", v.len()))),
        };
        match (angles, rotation) {
            (Some(_), Some(_)) => Err(self.err(matrix, format!("exclusive with {}", rpy.join(", ")))),
            (None, None) => Err(self.err(matrix, format!("is empty; give {} or {matrix}", rpy.join(", ")))),
            other => Ok(other),
        }
    }

    pub(super) fn base(&self) -> StageResult<Option<PoseSpec>> {
        let Some(position_mm) = self.triple(["base_x_mm", "base_y_mm", "base_z_mm"])? else {
            return match self.rotation(["base_rpy_x_deg", "base_rpy_y_deg", "base_rpy_z_deg"], "base_rotation") {
                Ok(_) => Err(self.err("base_x_mm", "is empty but the base has a rotation")),
                Err(_) => Ok(None),
            };
        };
        let (rpy_deg, rotation) =
            self.rotation(["base_rpy_x_deg", "base_rpy_y_deg", "base_rpy_z_deg"], "base_rotation")?;
        Ok(Some(PoseSpec {
            position_mm,
            rpy_deg,
            rotation,
        }))
    }

    pub(super) fn tool(&self) -> StageResult<Option<PartTool>> {
        let rpy = self.triple(["tool_rpy_x_deg", "tool_rpy_y_deg", "tool_rpy_z_deg"])?;
        match (self.triple(["tool_x_mm", "tool_y_mm", "tool_z_mm"])?, rpy) {
            (Some(xyz_mm), rpy) => Ok(Some(PartTool {
                xyz_mm,
                rpy_deg: rpy.unwrap_or_default(),
            })),
            (None, Some(_)) => Err(self.err("tool_x_mm", "is empty but the tool has a rotation")),
            (None, None) => Ok(None),
        }
    }

    /// Fails when a column another shape uses is set.
    fn unused(&self, shape: &str, columns: &[&str]) -> StageResult<()> {
        let set = |c: &&&str| match self.column(c).data_type() {
            DataType::List(_) => self.list(c).is_some(),
            DataType::Utf8 => self.opt_str(c).is_some(),
            _ => self.f64(c).is_some(),
        };
        match columns.iter().find(set) {
            Some(c) => Err(self.err(c, format!("is not used by shape {shape}; leave it empty"))),
            None => Ok(()),
        }
    }

    fn planes(&self, single: bool) -> StageResult<Vec<[f64; 4]>> {
        let v = self.list("planes").ok_or_else(|| self.err("planes", "is empty"))?;
        if v.is_empty() || v.len() % 4 != 0 || (single && v.len() != 4) {
            let expected = if single {
                "4 (a, b, c, lambda_mm)"
            } else {
                "4 per plane"
            };
            return Err(self.err("planes", format!("has {} values, expected {expected}", v.len())));
        }
        Ok(v.chunks(4).map(|p| [p[0], p[1], p[2], p[3]]).collect())
    }

    pub(super) fn obstacle(&self) -> StageResult<Obstacle> {
        const BOX: [&str; 9] = [
            "center_x_mm",
            "center_y_mm",
            "center_z_mm",
            "half_x_mm",
            "half_y_mm",
            "half_z_mm",
            "rpy_x_deg",
            "rpy_y_deg",
            "rpy_z_deg",
        ];
        const MESH: [&str; 2] = ["mesh_path", "mesh_scale_to_m"];
        let shape_name = self.str("shape")?;
        let shape = match shape_name {
            "box" => {
                self.unused(shape_name, &["planes", MESH[0], MESH[1]])?;
                let need = |names: [&str; 3]| {
                    self.triple(names)?
                        .ok_or_else(|| self.err(names[0], "is empty; a box needs its centre and half extents"))
                };
                Shape::Box {
                    center_mm: need(["center_x_mm", "center_y_mm", "center_z_mm"])?,
                    half_extents_mm: need(["half_x_mm", "half_y_mm", "half_z_mm"])?,
                    rpy_deg: self.triple(["rpy_x_deg", "rpy_y_deg", "rpy_z_deg"])?,
                }
            }
            "planes" | "half_space" => {
                self.unused(shape_name, &[&BOX[..], &MESH[..]].concat())?;
                let planes = self.planes(shape_name == "half_space")?;
                if shape_name == "planes" {
                    Shape::Planes { planes }
                } else {
                    Shape::HalfSpace { plane: planes[0] }
                }
            }
            "mesh" => {
                self.unused(shape_name, &[&BOX[..], &["planes"]].concat())?;
                Shape::Mesh {
                    path: self.str("mesh_path")?.to_string(),
                    scale_to_m: self.f64("mesh_scale_to_m"),
                }
            }
            other => {
                return Err(self.err(
                    "shape",
                    format!("unknown shape '{other}'; expected box, planes, half_space or mesh"),
                ))
            }
        };
        let exempt_links = self
            .list("exempt_links")
            .unwrap_or_default()
            .into_iter()
            .map(|v| {
                if v.is_finite() && v >= 0.0 && v.fract() == 0.0 {
                    Ok(v as usize)
                } else {
                    Err(self.err("exempt_links", format!("{v} is not a body index (0, 1, 2, ...)")))
                }
            })
            .collect::<Result<_, _>>()?;
        Ok(Obstacle {
            id: self.str("obstacle")?.to_string(),
            role: match self.opt_str("role") {
                Some(_) => self.name::<ObstacleRole>("role")?,
                None => ObstacleRole::default(),
            },
            shape,
            exempt_links,
        })
    }

    pub(super) fn task(&self) -> StageResult<Task> {
        let position_mm = self
            .triple(["x_mm", "y_mm", "z_mm"])?
            .ok_or_else(|| self.err("x_mm", "is empty"))?;
        let (rpy_deg, rotation) = self.rotation(["rpy_x_deg", "rpy_y_deg", "rpy_z_deg"], "rotation")?;
        let waypoints = self.list("path_waypoints_mm");
        let path = match (self.f64("path_duration_s"), waypoints) {
            (None, None) => None,
            (None, Some(_)) => return Err(self.err("path_duration_s", "is empty but the task has path waypoints")),
            (Some(duration_s), w) => {
                let w = w.unwrap_or_default();
                if w.len() % 3 != 0 {
                    return Err(self.err(
                        "path_waypoints_mm",
                        format!("has {} values, expected 3 (x, y, z) per point", w.len()),
                    ));
                }
                Some(TaskPath {
                    duration_s,
                    waypoints_mm: w.chunks(3).map(|p| [p[0], p[1], p[2]]).collect(),
                })
            }
        };
        Ok(Task {
            id: TaskId(self.str("task")?.to_string()),
            position_mm,
            rpy_deg,
            rotation,
            cluster: self.opt_str("cluster").map(str::to_string),
            path,
        })
    }
}
