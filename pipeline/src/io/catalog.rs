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
use crate::tableio;
use arrow::array::RecordBatch;
use arrow::compute::concat_batches;
use spindle_geometry::stl::TriangleMesh;
use spindle_motion::catalog::{self, Connection, Home, Part, PartId, Shape, TaskId};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::sync::Arc;

mod row;
#[cfg(test)]
mod tests;
mod write;

use row::Row;
pub(crate) use write::part_rows;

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
            let (mesh, dropped) = spindle_geometry::stl::parse_stl_counted(&bytes, &file, [s, s, s])
                .map_err(|e| StageError::input(format!("{}: obstacle '{}': {e}", p.origin, o.id)).file(&file))?;
            if let Some(w) = spindle_geometry::stl::degenerate_warning(&file, dropped) {
                eprintln!("warning: {}: obstacle '{}': {w}", p.origin, o.id);
            }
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
