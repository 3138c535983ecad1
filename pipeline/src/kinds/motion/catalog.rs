//! The part catalog as a stage input, in its two forms, and the conversion
//! of a part into catalog rows.
//!
//! - For people: a folder of per-part TOML files (or one file), format
//!   documented in `spindle_motion::catalog`; mesh paths are relative to
//!   the part file.
//! - For machines: a folder of Parquet tables `catalog_parts`,
//!   `catalog_obstacles`, `catalog_tasks`, `catalog_connections` and
//!   `catalog_homes` (defined in `schemas/`), each `<folder>/<table>.parquet`
//!   or a folder `<folder>/<table>/` of Parquet files (a sharded run's
//!   output). `catalog_parts` and `catalog_tasks` are required; a part's
//!   tasks come in row order; mesh paths are relative to the catalog folder.
//!
//! Both give the same `Part`: a TOML part turned into rows and read back is
//! equal to itself, so its costs are identical. A row that cannot become
//! part data fails its part alone, with the table file, row and field.

use crate::data::{collect_files, group_rows, str_col, take_rows, Fingerprint, InputData};
use crate::error::{StageError, StageResult};
use crate::kinds::batch;
use crate::tableio;
use arrow::array::{
    Array, ArrayRef, Float64Array, Float64Builder, ListArray, ListBuilder, RecordBatch, StringArray, StringBuilder,
};
use arrow::compute::concat_batches;
use arrow::datatypes::{DataType, Field};
use serde::de::DeserializeOwned;
use serde::Serialize;
use spindle_geometry::stl::TriangleMesh;
use spindle_motion::catalog::{
    self, Connection, Home, Obstacle, ObstacleRole, Part, PartId, PartTool, PoseSpec, Shape, Task, TaskId, TaskPath,
};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The catalog tables, in the order [`part_rows`] returns their batches.
pub(crate) const TABLES: [&str; 5] = [
    "catalog_parts",
    "catalog_obstacles",
    "catalog_tasks",
    "catalog_connections",
    "catalog_homes",
];

/// One part of a catalog: its id and the part, or why it cannot be read.
pub(crate) struct CatalogEntry {
    /// Part id (the file stem when a TOML file does not parse).
    pub id: String,
    /// The part, or a one-line reason naming the file (and row and field).
    pub part: StageResult<SourcedPart>,
}

/// A parsed part with where it came from.
pub(crate) struct SourcedPart {
    /// The part.
    pub part: Part,
    /// The file or folder it was read from, for messages.
    pub origin: String,
    /// Folder its mesh paths are relative to.
    pub dir: PathBuf,
    /// Hash of its source: the file's bytes, or its rows in every table.
    pub fingerprint: blake3::Hash,
}

/// Reads a catalog input (TOML files or Parquet tables), one entry per part.
pub(crate) fn load(data: &InputData, name: &str) -> StageResult<Vec<CatalogEntry>> {
    match data {
        InputData::Path { path, format } if format == "toml" => load_toml(path),
        InputData::Path { path, format } if format == "parquet" => load_tables(path),
        InputData::Path { path, format } => Err(StageError::input(format!(
            "input '{name}': catalog format '{format}' is not supported; use a folder of per-part TOML files or of catalog Parquet tables"
        ))
        .file(path.display().to_string())),
        other => Err(StageError::input(format!("input '{name}' is not a catalog: {other:?}"))),
    }
}

/// The STL meshes a part references (world coordinates in metres, by path)
/// and its fingerprint extended by their bytes.
pub(crate) fn load_meshes(p: &SourcedPart) -> StageResult<(BTreeMap<String, TriangleMesh>, blake3::Hash)> {
    let mut fp = Fingerprint::new().bytes(p.fingerprint.as_bytes());
    let mut meshes = BTreeMap::new();
    for o in &p.part.obstacles {
        if let Shape::Mesh { path, scale_to_m } = &o.shape {
            let mesh_file = p.dir.join(path);
            let file = mesh_file.display().to_string();
            let bytes = std::fs::read(&mesh_file)
                .map_err(|e| StageError::io(format!("{}: obstacle '{}': {file}: {e}", p.origin, o.id)).file(&file))?;
            let s = scale_to_m.unwrap_or(1e-3);
            let mesh = spindle_geometry::stl::parse_stl(&bytes, &file, [s, s, s])
                .map_err(|e| StageError::input(format!("{}: obstacle '{}': {e}", p.origin, o.id)).file(&file))?;
            fp = fp.bytes(path.as_bytes()).bytes(&bytes);
            meshes.insert(path.clone(), mesh);
        }
    }
    Ok((meshes, fp.finish()))
}

fn load_toml(path: &Path) -> StageResult<Vec<CatalogEntry>> {
    let dir = path.display().to_string();
    let files = if path.is_file() {
        vec![path.to_path_buf()]
    } else {
        let mut files = Vec::new();
        collect_files(path, &mut files).map_err(|e| StageError::io(format!("{dir}: {e}")).file(&dir))?;
        files.retain(|f| f.extension().is_some_and(|e| e == "toml"));
        files.sort();
        files
    };
    if files.is_empty() {
        return Err(StageError::input(format!("{dir}: no per-part .toml files")).file(dir));
    }
    Ok(files
        .into_iter()
        .map(|file| {
            let origin = file.display().to_string();
            let part = std::fs::read_to_string(&file)
                .map_err(|e| StageError::io(format!("{origin}: {e}")).file(&origin))
                .and_then(|text| {
                    let part = catalog::parse_part(&text)
                        .map_err(|e| StageError::input(format!("{origin}: {e}")).file(&origin))?;
                    Ok(SourcedPart {
                        part,
                        dir: file.parent().unwrap_or(Path::new(".")).to_path_buf(),
                        fingerprint: Fingerprint::new().bytes(text.as_bytes()).finish(),
                        origin: origin.clone(),
                    })
                });
            let id = match &part {
                Ok(p) => p.part.id.0.clone(),
                Err(_) => file
                    .file_stem()
                    .map(|s| s.to_string_lossy().into_owned())
                    .unwrap_or_default(),
            };
            CatalogEntry { id, part }
        })
        .collect())
}

/// One catalog table: all its rows, and the rows of each part in order.
struct Table {
    origin: String,
    batch: RecordBatch,
    by_part: BTreeMap<String, Vec<u32>>,
}

impl Table {
    fn read(dir: &Path, name: &'static str) -> StageResult<Option<Self>> {
        let def = spindle_schemas::table(name).expect("catalog tables are defined");
        let file = dir.join(format!("{name}.parquet"));
        let folder = dir.join(name);
        let (origin, files) = if file.is_file() {
            (file.display().to_string(), vec![file])
        } else if folder.is_dir() {
            let mut files = Vec::new();
            let at = folder.display().to_string();
            collect_files(&folder, &mut files).map_err(|e| StageError::io(format!("{at}: {e}")).file(&at))?;
            files.retain(|f| tableio::format_of(f) == Some("parquet"));
            files.sort();
            (folder.display().to_string(), files)
        } else {
            return Ok(None);
        };
        let batches = files
            .iter()
            .map(|f| {
                tableio::read_input_table(f, "parquet", def)
                    .map_err(|e| StageError::input(e).file(f.display().to_string()))
            })
            .collect::<StageResult<Vec<_>>>()?;
        let schema = Arc::new(def.arrow_schema());
        let batch =
            concat_batches(&schema, &batches).map_err(|e| StageError::input(format!("{origin}: {e}")).file(&origin))?;
        let by_part = group_rows(&batch, "part", "part")?.into_iter().collect();
        Ok(Some(Self { origin, batch, by_part }))
    }

    fn rows(&self, part: &str) -> &[u32] {
        self.by_part.get(part).map_or(&[], Vec::as_slice)
    }

    fn row(&self, i: u32) -> Row<'_> {
        Row {
            table: self,
            row: i as usize,
        }
    }
}

fn load_tables(dir: &Path) -> StageResult<Vec<CatalogEntry>> {
    let at = dir.display().to_string();
    if !dir.is_dir() {
        return Err(StageError::input(format!(
            "{at}: a Parquet catalog is a folder of catalog tables ({})",
            TABLES.join(", ")
        ))
        .file(at));
    }
    let mut tables = Vec::with_capacity(TABLES.len());
    for name in TABLES {
        tables.push(Table::read(dir, name)?);
    }
    let missing =
        |name: &str| StageError::input(format!("{at}: no table {name} ({name}.parquet or {name}/)")).file(&at);
    let parts = tables[0].as_ref().ok_or_else(|| missing(TABLES[0]))?;
    if tables[2].is_none() {
        return Err(missing(TABLES[2]));
    }
    // Parts in catalog_parts order, then ids other tables name without a part row.
    let ids = str_col(&parts.batch, "part")?;
    let mut order: Vec<String> = Vec::new();
    for i in 0..parts.batch.num_rows() {
        if parts.rows(ids.value(i))[0] == i as u32 {
            order.push(ids.value(i).to_string());
        }
    }
    let orphans: BTreeSet<&String> = tables
        .iter()
        .flatten()
        .flat_map(|t| t.by_part.keys())
        .filter(|id| !parts.by_part.contains_key(*id))
        .collect();
    order.extend(orphans.into_iter().cloned());
    Ok(order
        .into_iter()
        .map(|id| {
            let part = table_part(dir, &id, &tables);
            CatalogEntry { id, part }
        })
        .collect())
}

fn table_part(dir: &Path, id: &str, tables: &[Option<Table>]) -> StageResult<SourcedPart> {
    let origin = format!("{}: part '{id}'", dir.display());
    let mut fp = Fingerprint::new();
    for (name, table) in TABLES.iter().zip(tables) {
        if let Some(t) = table {
            fp = fp.bytes(name.as_bytes()).batch(&take_rows(&t.batch, t.rows(id))?)?;
        }
    }
    let [Some(parts), obstacles, Some(tasks), connections, homes] = tables else {
        unreachable!("load_tables checked the required tables");
    };
    let part_rows = parts.rows(id);
    let head = match part_rows {
        [] => {
            let named: Vec<&str> = TABLES
                .iter()
                .zip(tables)
                .filter(|(_, t)| t.as_ref().is_some_and(|t| !t.rows(id).is_empty()))
                .map(|(n, _)| *n)
                .collect();
            return Err(StageError::input(format!(
                "{origin}: has rows in {} but none in catalog_parts",
                named.join(", ")
            ))
            .file(dir.display().to_string())
            .field("part"));
        }
        [row] => parts.row(*row),
        [first, second, ..] => {
            return Err(StageError::input(format!(
                "{}: rows {} and {}: part '{id}' is defined twice",
                parts.origin,
                first + 1,
                second + 1
            ))
            .file(&parts.origin)
            .row(u64::from(*second) + 1)
            .field("part"))
        }
    };
    let part = Part {
        id: PartId(id.to_string()),
        robot: head.str("robot")?.to_string(),
        family: head.opt_str("family").map(str::to_string),
        base: head.base()?,
        tool: head.tool()?,
        obstacles: rows_of(obstacles, id)
            .iter()
            .map(Row::obstacle)
            .collect::<Result<_, _>>()?,
        tasks: tasks
            .rows(id)
            .iter()
            .map(|&i| tasks.row(i).task())
            .collect::<Result<_, _>>()?,
        connections: rows_of(connections, id)
            .iter()
            .map(|r| {
                Ok(Connection {
                    a: TaskId(r.str("a")?.to_string()),
                    b: TaskId(r.str("b")?.to_string()),
                    kind: r.name("kind")?,
                })
            })
            .collect::<StageResult<_>>()?,
        homes: rows_of(homes, id)
            .iter()
            .map(|r| {
                Ok(Home {
                    id: r.str("home")?.to_string(),
                    joints_deg: r.list("joints_deg").unwrap_or_default(),
                })
            })
            .collect::<StageResult<_>>()?,
    };
    Ok(SourcedPart {
        part,
        origin,
        dir: dir.to_path_buf(),
        fingerprint: fp.finish(),
    })
}

/// The rows of part `id` in an optional table.
fn rows_of<'a>(table: &'a Option<Table>, id: &str) -> Vec<Row<'a>> {
    table
        .as_ref()
        .map(|t| t.rows(id).iter().map(|&i| t.row(i)).collect())
        .unwrap_or_default()
}

/// One row of a catalog table, read field by field with errors naming the
/// table file, the row (1-based) and the field.
struct Row<'a> {
    table: &'a Table,
    row: usize,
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

    fn opt_str(&self, name: &str) -> Option<&str> {
        let c = self.column(name).as_any().downcast_ref::<StringArray>()?;
        (!c.is_null(self.row)).then(|| c.value(self.row))
    }

    fn str(&self, name: &str) -> StageResult<&str> {
        self.opt_str(name).ok_or_else(|| self.err(name, "is empty"))
    }

    fn f64(&self, name: &str) -> Option<f64> {
        let c = self.column(name).as_any().downcast_ref::<Float64Array>()?;
        (!c.is_null(self.row)).then(|| c.value(self.row))
    }

    fn list(&self, name: &str) -> Option<Vec<f64>> {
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
    fn name<T: DeserializeOwned>(&self, field: &str) -> StageResult<T> {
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

    fn base(&self) -> StageResult<Option<PoseSpec>> {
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

    fn tool(&self) -> StageResult<Option<PartTool>> {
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

    fn obstacle(&self) -> StageResult<Obstacle> {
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

    fn task(&self) -> StageResult<Task> {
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A part using every field the TOML format has.
    const FULL: &str = r#"
id = "full"
robot = "viper_s650"
base = { position_mm = [10, -20, 5], rotation = [[0, -1, 0], [1, 0, 0], [0, 0, 1]] }
tool = { xyz_mm = [0, 0, 120], rpy_deg = [0, -90, 0] }
[[obstacles]]
id = "clamp"
role = "fixture"
shape = { kind = "box", center_mm = [400, 0, 50], half_extents_mm = [10, 20, 30], rpy_deg = [0, 0, 15] }
exempt_links = [1, 2]
[[obstacles]]
id = "casting"
shape = { kind = "mesh", path = "meshes/casting.stl", scale_to_m = 0.001 }
[[obstacles]]
id = "wedge"
shape = { kind = "planes", planes = [[1, 0, 0, -300], [0, 0, -1, 40]] }
[[tasks]]
id = "A"
position_mm = [450, 10, 60]
rpy_deg = [180, 0, 30]
cluster = "top"
path = { duration_s = 1.5, waypoints_mm = [[460, 10, 60], [470, 12, 60]] }
[[tasks]]
id = "B"
position_mm = [450, -40, 30]
rotation = [[0, 0, 1], [0, 1, 0], [-1, 0, 0]]
path = { duration_s = 0.25 }
[[connections]]
a = "A"
b = "B"
kind = "forbidden"
[[homes]]
id = "rest"
joints_deg = [0, -90, 180, 0, 0, 0]
"#;

    fn repo() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
    }

    /// Writes parts as catalog tables into `dir`.
    fn write_tables(dir: &Path, parts: &[Part]) {
        let rows: Vec<Vec<RecordBatch>> = parts.iter().map(|p| part_rows(p).unwrap()).collect();
        for (k, name) in TABLES.iter().enumerate() {
            let def = spindle_schemas::table(name).unwrap();
            let batches: Vec<RecordBatch> = rows.iter().map(|r| r[k].clone()).collect();
            tableio::write_table(&dir.join(format!("{name}.parquet")), def, &batches).unwrap();
        }
    }

    fn read_back(dir: &Path) -> Vec<CatalogEntry> {
        load_tables(dir).unwrap()
    }

    fn table(dir: &Path, name: &str) -> RecordBatch {
        let batches = tableio::read_parquet(&dir.join(format!("{name}.parquet"))).unwrap();
        concat_batches(&batches[0].schema(), &batches).unwrap()
    }

    /// Rewrites one table of `dir` with `column` replaced.
    fn replace(dir: &Path, name: &str, column: &str, values: ArrayRef) {
        let b = table(dir, name);
        let mut columns = b.columns().to_vec();
        columns[b.schema().index_of(column).unwrap()] = values;
        let def = spindle_schemas::table(name).unwrap();
        let batch = RecordBatch::try_new(Arc::new(def.arrow_schema()), columns).unwrap();
        tableio::write_table(&dir.join(format!("{name}.parquet")), def, &[batch]).unwrap();
    }

    fn strings(dir: &Path, name: &str, column: &str, row: usize, value: Option<&str>) -> ArrayRef {
        let b = table(dir, name);
        let c = str_col(&b, column).unwrap();
        Arc::new(StringArray::from_iter((0..c.len()).map(|i| {
            if i == row {
                value
            } else {
                (!c.is_null(i)).then(|| c.value(i))
            }
        })))
    }

    fn typed_error_of(entries: &[CatalogEntry], id: &str) -> StageError {
        match &entries.iter().find(|e| e.id == id).unwrap().part {
            Ok(_) => panic!("part {id} read without error"),
            Err(e) => e.clone(),
        }
    }

    fn error_of(entries: &[CatalogEntry], id: &str) -> String {
        typed_error_of(entries, id).message
    }

    #[test]
    fn every_toml_field_survives_the_tables() {
        let mut parts = vec![catalog::parse_part(FULL).unwrap()];
        let mut scenes: Vec<PathBuf> = std::fs::read_dir(repo().join("datasets/scenes"))
            .unwrap()
            .map(|e| e.unwrap().path())
            .collect();
        scenes.sort();
        for f in scenes {
            parts.push(catalog::parse_part(&std::fs::read_to_string(f).unwrap()).unwrap());
        }
        let dir = tempfile::tempdir().unwrap();
        write_tables(dir.path(), &parts);
        let back = read_back(dir.path());
        assert_eq!(back.len(), parts.len());
        for (entry, part) in back.iter().zip(&parts) {
            assert_eq!(entry.id, part.id.0);
            let read = entry.part.as_ref().unwrap();
            assert_eq!(&read.part, part, "part {}", part.id.0);
            assert_eq!(read.dir, dir.path());
        }
        // A part's fingerprint covers its rows only: another part's change leaves it.
        let before: Vec<_> = back.iter().map(|e| e.part.as_ref().unwrap().fingerprint).collect();
        parts[1].tasks[0].position_mm[0] += 1.0;
        write_tables(dir.path(), &parts);
        let after: Vec<_> = read_back(dir.path())
            .iter()
            .map(|e| e.part.as_ref().unwrap().fingerprint)
            .collect();
        assert_eq!(before[0], after[0]);
        assert_ne!(before[1], after[1]);
        assert_eq!(before[2..], after[2..]);
    }

    #[test]
    fn sharded_tables_read_as_one_catalog() {
        let a = catalog::parse_part(FULL).unwrap();
        let b = catalog::parse_part(&FULL.replacen("id = \"full\"", "id = \"other\"", 1)).unwrap();
        let dir = tempfile::tempdir().unwrap();
        for (k, part) in [&a, &b].into_iter().enumerate() {
            let shard = tempfile::tempdir().unwrap();
            write_tables(shard.path(), std::slice::from_ref(part));
            for name in TABLES {
                let dest = dir.path().join(name).join(format!("shard={k}"));
                std::fs::create_dir_all(&dest).unwrap();
                std::fs::copy(
                    shard.path().join(format!("{name}.parquet")),
                    dest.join("part-0.parquet"),
                )
                .unwrap();
            }
        }
        let back = read_back(dir.path());
        let parts: Vec<&Part> = back.iter().map(|e| &e.part.as_ref().unwrap().part).collect();
        assert_eq!(parts, [&a, &b]);
    }

    #[test]
    fn bad_rows_fail_their_part_naming_table_row_and_field() {
        let parts: Vec<Part> = ["a", "b", "c", "d", "e", "f"]
            .iter()
            .map(|id| catalog::parse_part(&FULL.replacen("id = \"full\"", &format!("id = \"{id}\""), 1)).unwrap())
            .collect();
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        write_tables(d, &parts);
        // Three obstacles and two tasks per part, in part order.
        replace(
            d,
            "catalog_obstacles",
            "shape",
            strings(d, "catalog_obstacles", "shape", 3, Some("sphere")),
        );
        replace(
            d,
            "catalog_obstacles",
            "role",
            strings(d, "catalog_obstacles", "role", 6, Some("floor")),
        );
        replace(d, "catalog_tasks", "rpy_y_deg", {
            let b = table(d, "catalog_tasks");
            let c = crate::data::f64_col(&b, "rpy_y_deg").unwrap().clone();
            Arc::new(Float64Array::from_iter(
                (0..c.len()).map(|i| (i != 6 && !c.is_null(i)).then(|| c.value(i))),
            ))
        });
        replace(
            d,
            "catalog_connections",
            "kind",
            strings(d, "catalog_connections", "kind", 4, Some("maybe")),
        );
        replace(
            d,
            "catalog_parts",
            "part",
            strings(d, "catalog_parts", "part", 5, Some("a")),
        );
        let entries = read_back(d);
        let ids: Vec<&str> = entries.iter().map(|e| e.id.as_str()).collect();
        assert_eq!(
            ids,
            ["a", "b", "c", "d", "e", "f"],
            "f has rows but no part row of its own"
        );
        let e = error_of(&entries, "a");
        assert!(
            e.contains("catalog_parts.parquet: rows 1 and 6: part 'a' is defined twice"),
            "{e}"
        );
        let e = error_of(&entries, "b");
        assert!(
            e.contains("catalog_obstacles.parquet: row 4: field 'shape': unknown shape 'sphere'"),
            "{e}"
        );
        let typed = typed_error_of(&entries, "b");
        assert_eq!(typed.kind, crate::error::ErrorKind::Input);
        assert!(
            typed
                .file
                .as_deref()
                .is_some_and(|f| f.ends_with("catalog_obstacles.parquet")),
            "{typed:?}"
        );
        assert_eq!((typed.row, typed.field.as_deref()), (Some(4), Some("shape")));
        let twice = typed_error_of(&entries, "a");
        assert_eq!((twice.row, twice.field.as_deref()), (Some(6), Some("part")));
        let e = error_of(&entries, "c");
        assert!(
            e.contains("catalog_obstacles.parquet: row 7: field 'role': unknown variant `floor`"),
            "{e}"
        );
        let e = error_of(&entries, "d");
        assert!(
            e.contains("catalog_tasks.parquet: row 7: field 'rpy_y_deg': is empty; give all of rpy_x_deg, rpy_y_deg, rpy_z_deg or none"),
            "{e}"
        );
        let e = error_of(&entries, "e");
        assert!(e.contains("catalog_connections.parquet: row 5: field 'kind'"), "{e}");
        let e = error_of(&entries, "f");
        assert!(
            e.contains("part 'f': has rows in catalog_obstacles, catalog_tasks, catalog_connections, catalog_homes but none in catalog_parts"),
            "{e}"
        );
        assert!(entries
            .iter()
            .all(|e| e.part.as_ref().map_or_else(|m| !m.message.contains('\n'), |_| false)));
    }

    #[test]
    fn shapes_lists_and_links_are_checked() {
        let part = catalog::parse_part(FULL).unwrap();
        let cases: [(&str, &str, ArrayRef, &str); 4] = [
            (
                "catalog_obstacles",
                "planes",
                {
                    let mut b = ListBuilder::new(Float64Builder::new()).with_field(Field::new(
                        "item",
                        DataType::Float64,
                        false,
                    ));
                    b.append(false);
                    b.append(false);
                    b.values().append_slice(&[1.0, 0.0, 0.0, -300.0, 0.0]);
                    b.append(true);
                    Arc::new(b.finish())
                },
                "row 3: field 'planes': has 5 values, expected 4 per plane",
            ),
            (
                "catalog_obstacles",
                "exempt_links",
                {
                    let mut b = ListBuilder::new(Float64Builder::new()).with_field(Field::new(
                        "item",
                        DataType::Float64,
                        false,
                    ));
                    b.values().append_slice(&[1.5]);
                    b.append(true);
                    b.append(false);
                    b.append(false);
                    Arc::new(b.finish())
                },
                "row 1: field 'exempt_links': 1.5 is not a body index",
            ),
            (
                "catalog_obstacles",
                "mesh_path",
                Arc::new(StringArray::from(vec![Some("x.stl"), Some("meshes/casting.stl"), None])),
                "row 1: field 'mesh_path': is not used by shape box; leave it empty",
            ),
            (
                "catalog_tasks",
                "rotation",
                {
                    let mut b = ListBuilder::new(Float64Builder::new()).with_field(Field::new(
                        "item",
                        DataType::Float64,
                        false,
                    ));
                    b.values().append_slice(&[1.0; 9]);
                    b.append(true);
                    b.values().append_slice(&[1.0; 6]);
                    b.append(true);
                    Arc::new(b.finish())
                },
                "row 1: field 'rotation': exclusive with rpy_x_deg, rpy_y_deg, rpy_z_deg",
            ),
        ];
        for (name, column, values, expected) in cases {
            let dir = tempfile::tempdir().unwrap();
            write_tables(dir.path(), std::slice::from_ref(&part));
            replace(dir.path(), name, column, values);
            let e = error_of(&read_back(dir.path()), "full");
            assert!(e.contains(&format!("{name}.parquet: {expected}")), "{e}");
        }
        let dir = tempfile::tempdir().unwrap();
        write_tables(dir.path(), &[part]);
        std::fs::remove_file(dir.path().join("catalog_tasks.parquet")).unwrap();
        let e = load_tables(dir.path()).map(|_| ()).unwrap_err().message;
        assert!(
            e.contains("no table catalog_tasks (catalog_tasks.parquet or catalog_tasks/)"),
            "{e}"
        );
    }
}
