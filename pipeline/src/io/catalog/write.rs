//! A part as rows of the catalog tables.

use super::TABLES;
use crate::kinds::batch;
use arrow::array::{ArrayRef, Float64Builder, ListBuilder, RecordBatch, StringBuilder};
use arrow::datatypes::{DataType, Field};
use serde::Serialize;
use spindle_motion::catalog::{Part, Shape};
use std::sync::Arc;

/// Builds the columns of one catalog table row by row.
struct Columns {
    columns: Vec<Column>,
}

enum Column {
    Str(StringBuilder),
    F64(Float64Builder),
    List(ListBuilder<Float64Builder>),
}

/// One cell of a row being appended.
enum Cell<'a> {
    Str(Option<&'a str>),
    F64(Option<f64>),
    List(Option<&'a [f64]>),
}

impl Columns {
    fn new(table: &str) -> Self {
        let def = spindle_schemas::table(table).expect("catalog tables are defined");
        let columns = def
            .columns
            .iter()
            .map(|c| match c.ty.arrow() {
                DataType::Utf8 => Column::Str(StringBuilder::new()),
                DataType::Float64 => Column::F64(Float64Builder::new()),
                _ => Column::List(ListBuilder::new(Float64Builder::new()).with_field(Field::new(
                    "item",
                    DataType::Float64,
                    false,
                ))),
            })
            .collect();
        Self { columns }
    }

    fn push(&mut self, cells: &[Cell]) {
        for (column, cell) in self.columns.iter_mut().zip(cells) {
            match (column, cell) {
                (Column::Str(b), Cell::Str(v)) => b.append_option(*v),
                (Column::F64(b), Cell::F64(v)) => b.append_option(*v),
                (Column::List(b), Cell::List(v)) => {
                    if let Some(v) = v {
                        b.values().append_slice(v);
                    }
                    b.append(v.is_some());
                }
                _ => unreachable!("cells follow the table definition"),
            }
        }
    }

    fn finish(self, table: &str) -> Result<RecordBatch, String> {
        let arrays = self
            .columns
            .into_iter()
            .map(|c| -> ArrayRef {
                match c {
                    Column::Str(mut b) => Arc::new(b.finish()),
                    Column::F64(mut b) => Arc::new(b.finish()),
                    Column::List(mut b) => Arc::new(b.finish()),
                }
            })
            .collect();
        batch(table, arrays)
    }
}

fn name_of<T: Serialize>(v: &T) -> String {
    serde_json::to_value(v)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_default()
}

fn xyz(v: Option<[f64; 3]>) -> [Cell<'static>; 3] {
    [0, 1, 2].map(|k| Cell::F64(v.map(|v| v[k])))
}

fn flat<const N: usize>(rows: &[[f64; N]]) -> Vec<f64> {
    rows.iter().flatten().copied().collect()
}

fn list(v: &[f64]) -> Cell<'_> {
    Cell::List((!v.is_empty()).then_some(v))
}

/// A part as rows of the catalog tables: one batch per table of [`TABLES`].
pub(crate) fn part_rows(part: &Part) -> Result<Vec<RecordBatch>, String> {
    let mut parts = Columns::new(TABLES[0]);
    let base_rotation = part.base.as_ref().and_then(|b| b.rotation).map(|r| flat(&r));
    let mut cells = vec![
        Cell::Str(Some(part.id.0.as_str())),
        Cell::Str(Some(part.robot.as_str())),
    ];
    cells.extend(xyz(part.base.as_ref().map(|b| b.position_mm)));
    cells.extend(xyz(part.base.as_ref().and_then(|b| b.rpy_deg)));
    cells.push(Cell::List(base_rotation.as_deref()));
    cells.extend(xyz(part.tool.as_ref().map(|t| t.xyz_mm)));
    cells.extend(xyz(part.tool.as_ref().map(|t| t.rpy_deg)));
    cells.push(Cell::Str(part.family.as_deref()));
    parts.push(&cells);

    let mut obstacles = Columns::new(TABLES[1]);
    for o in &part.obstacles {
        let role = name_of(&o.role);
        let exempt: Vec<f64> = o.exempt_links.iter().map(|&l| l as f64).collect();
        let (kind, centre, half, rpy, planes, mesh) = match &o.shape {
            Shape::Box {
                center_mm,
                half_extents_mm,
                rpy_deg,
            } => (
                "box",
                Some(*center_mm),
                Some(*half_extents_mm),
                *rpy_deg,
                Vec::new(),
                None,
            ),
            Shape::Planes { planes } => ("planes", None, None, None, flat(planes), None),
            Shape::HalfSpace { plane } => ("half_space", None, None, None, plane.to_vec(), None),
            Shape::Mesh { path, scale_to_m } => ("mesh", None, None, None, Vec::new(), Some((path, *scale_to_m))),
        };
        let mut cells = vec![
            Cell::Str(Some(part.id.0.as_str())),
            Cell::Str(Some(o.id.as_str())),
            Cell::Str(Some(role.as_str())),
            Cell::Str(Some(kind)),
        ];
        cells.extend(xyz(centre));
        cells.extend(xyz(half));
        cells.extend(xyz(rpy));
        cells.push(list(&planes));
        cells.push(Cell::Str(mesh.map(|m| m.0.as_str())));
        cells.push(Cell::F64(mesh.and_then(|m| m.1)));
        cells.push(list(&exempt));
        obstacles.push(&cells);
    }

    let mut tasks = Columns::new(TABLES[2]);
    for t in &part.tasks {
        let rotation = t.rotation.map(|r| flat(&r));
        let waypoints = t.path.as_ref().map(|p| flat(&p.waypoints_mm)).unwrap_or_default();
        let mut cells = vec![Cell::Str(Some(part.id.0.as_str())), Cell::Str(Some(t.id.0.as_str()))];
        cells.extend(xyz(Some(t.position_mm)));
        cells.extend(xyz(t.rpy_deg));
        cells.push(Cell::List(rotation.as_deref()));
        cells.push(Cell::Str(t.cluster.as_deref()));
        cells.push(Cell::F64(t.path.as_ref().map(|p| p.duration_s)));
        cells.push(list(&waypoints));
        tasks.push(&cells);
    }

    let mut connections = Columns::new(TABLES[3]);
    for c in &part.connections {
        let kind = name_of(&c.kind);
        connections.push(&[
            Cell::Str(Some(part.id.0.as_str())),
            Cell::Str(Some(c.a.0.as_str())),
            Cell::Str(Some(c.b.0.as_str())),
            Cell::Str(Some(kind.as_str())),
        ]);
    }

    let mut homes = Columns::new(TABLES[4]);
    for h in &part.homes {
        homes.push(&[
            Cell::Str(Some(part.id.0.as_str())),
            Cell::Str(Some(h.id.as_str())),
            Cell::List(Some(&h.joints_deg)),
        ]);
    }
    [parts, obstacles, tasks, connections, homes]
        .into_iter()
        .zip(TABLES)
        .map(|(c, name)| c.finish(name))
        .collect()
}
