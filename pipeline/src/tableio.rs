//! Table IO through arrow-rs and `parquet`: checked reads of CSV, NDJSON and
//! Parquet inputs against their `schemas/` definition, and atomic Parquet
//! writes (zstd, statistics, bounded row groups, schema name and version in
//! the key-value metadata).
//!
//! Every file is written under a temporary name in its final folder and
//! renamed when complete, so a killed run never leaves a truncated file.

use arrow::array::{new_null_array, Array, ArrayRef, RecordBatch};
use arrow::compute::{cast, concat_batches};
use arrow::datatypes::{DataType, Schema, SchemaRef};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use parquet::arrow::ArrowWriter;
use parquet::basic::{Compression, ZstdLevel};
use parquet::file::metadata::KeyValue;
use parquet::file::properties::{EnabledStatistics, WriterProperties};
use spindle_schemas::TableDef;
use std::fs::File;
use std::io::{BufWriter, Cursor, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Rows per Parquet row group.
pub const ROW_GROUP_ROWS: usize = 65_536;

/// This process as `<pid>@<host>`: temporary names carry it so that shards
/// on different machines writing to one shared out_dir never pick the same
/// name (containers often all run as pid 1).
pub fn process_tag() -> &'static str {
    static TAG: std::sync::OnceLock<String> = std::sync::OnceLock::new();
    TAG.get_or_init(|| format!("{}@{}", std::process::id(), host_name()))
}

/// The host name, reduced to letters, digits, `-` and `.` for file names.
pub fn host_name() -> String {
    let raw = std::fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .or_else(|| std::env::var("HOSTNAME").ok())
        .unwrap_or_default();
    let name: String = raw
        .trim()
        .chars()
        .filter(|c| c.is_ascii_alphanumeric() || *c == '-' || *c == '.')
        .collect();
    if name.is_empty() {
        "host".into()
    } else {
        name
    }
}

/// Whether a temporary made by the process `tag` (see [`process_tag`]) and
/// last modified `age` ago is a leftover: its process, on this host, has
/// ended, or (another host's, whose processes cannot be seen) it is over an
/// hour old.
pub fn temporary_is_stale(tag: &str, age: std::time::Duration) -> bool {
    let hour = std::time::Duration::from_secs(3600);
    match tag.split_once('@') {
        Some((pid, host)) if cfg!(target_os = "linux") && host == host_name() => !Path::new("/proc").join(pid).exists(),
        _ => age > hour,
    }
}

/// Removes the leftover temporaries of killed runs (files named by
/// [`TempPath`], whose process [is gone](temporary_is_stale)) in `dir` and
/// its folders down to `depth` levels, skipping hidden folders (the run
/// cache sweeps its own).
pub fn sweep_stale_temporaries(dir: &Path, depth: usize) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let Ok(kind) = e.file_type() else { continue };
        if kind.is_dir() {
            if depth > 0 && !name.starts_with('.') {
                sweep_stale_temporaries(&e.path(), depth - 1);
            }
            continue;
        }
        let Some((_, tag)) = name.strip_prefix('.').and_then(|n| n.rsplit_once(TMP_MARK)) else {
            continue;
        };
        let age = e
            .metadata()
            .and_then(|m| m.modified())
            .ok()
            .and_then(|t| t.elapsed().ok())
            .unwrap_or_default();
        if temporary_is_stale(tag, age) {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

/// Marks a temporary file's name: `.<name>.tmp-<pid>@<host>`.
const TMP_MARK: &str = ".tmp-";

/// A temporary path next to its destination, removed unless persisted.
pub(crate) struct TempPath {
    tmp: PathBuf,
    dest: PathBuf,
    persisted: bool,
}

impl TempPath {
    /// Names the temporary path next to `dest`, creating the parent folders.
    fn beside(dest: &Path) -> Result<Self, String> {
        let parent = dest.parent().unwrap_or(Path::new("."));
        std::fs::create_dir_all(parent).map_err(|e| format!("{}: cannot create folder: {e}", parent.display()))?;
        let name = dest
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        Ok(Self {
            tmp: parent.join(format!(".{name}{TMP_MARK}{}", process_tag())),
            dest: dest.to_path_buf(),
            persisted: false,
        })
    }

    /// Creates the temporary file next to `dest` (and the parent folders).
    pub(crate) fn create(dest: &Path) -> Result<(Self, File), String> {
        let path = Self::beside(dest)?;
        let file = File::create(&path.tmp).map_err(|e| format!("{}: cannot write: {e}", path.tmp.display()))?;
        Ok((path, file))
    }

    /// Syncs `file` and renames the temporary path onto the destination.
    pub(crate) fn persist(mut self, file: File) -> Result<(), String> {
        file.sync_all().map_err(|e| format!("{}: {e}", self.tmp.display()))?;
        std::fs::rename(&self.tmp, &self.dest)
            .map_err(|e| format!("{}: cannot rename into place: {e}", self.dest.display()))?;
        self.persisted = true;
        Ok(())
    }
}

impl Drop for TempPath {
    fn drop(&mut self) {
        if !self.persisted {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

/// A file written whole under its temporary name, not yet synced or renamed
/// into place: [`persist_all`] does both for many files at once, so their
/// syncs overlap instead of queueing one after the other.
pub struct Pending {
    path: TempPath,
    /// The open file; `None` once closed to bound open descriptors (it is
    /// reopened to sync).
    file: Option<File>,
}

impl Pending {
    /// Closes the file, keeping the temporary path (so that many pending
    /// files do not hold as many descriptors).
    pub fn close(mut self) -> Self {
        self.file = None;
        self
    }

    fn persist(self) -> Result<(), String> {
        let file = match self.file {
            Some(f) => f,
            None => File::open(&self.path.tmp).map_err(|e| format!("{}: {e}", self.path.tmp.display()))?,
        };
        self.path.persist(file)
    }
}

/// Writes `bytes` to a temporary file next to `dest`, to be persisted later.
pub fn write_pending(dest: &Path, bytes: &[u8]) -> Result<Pending, String> {
    let (path, mut file) = TempPath::create(dest)?;
    file.write_all(bytes).map_err(|e| format!("{}: {e}", dest.display()))?;
    Ok(Pending { path, file: Some(file) })
}

/// Like [`write_pending`], but when `source` (a cache entry's file) holds
/// exactly `bytes`, the temporary is a hard link to it, so the bytes are
/// stored once; `None` when `dest` already is that file. Falls back to
/// writing `bytes` when linking is not possible (another file system, a
/// missing or different source). Safe because neither copy is ever written
/// in place: outputs and entries are replaced by renames only.
pub fn link_pending(dest: &Path, source: &Path, bytes: &[u8]) -> Result<Option<Pending>, String> {
    if !std::fs::read(source).is_ok_and(|held| held == bytes) {
        return write_pending(dest, bytes).map(Some);
    }
    if same_file(dest, source) {
        return Ok(None);
    }
    let path = TempPath::beside(dest)?;
    let _ = std::fs::remove_file(&path.tmp);
    if std::fs::hard_link(source, &path.tmp).is_err() {
        return write_pending(dest, bytes).map(Some);
    }
    Ok(Some(Pending { path, file: None }))
}

/// Whether `a` and `b` are one file (two links to the same inode): renaming
/// one link onto another of the same file is a no-op that leaves the first.
#[cfg(unix)]
fn same_file(a: &Path, b: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    match (std::fs::metadata(a), std::fs::metadata(b)) {
        (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
        _ => false,
    }
}

/// Without inode numbers no two paths are taken for one file.
#[cfg(not(unix))]
fn same_file(_: &Path, _: &Path) -> bool {
    false
}

/// Most syncs [`persist_all`] runs at once.
const SYNC_THREADS: usize = 8;

/// Syncs pending files and renames each into place (the renames in the
/// given order, after every sync). The syncs run on a few threads at once:
/// a sync waits for the disk, not the processor. On an error nothing more
/// is renamed and the remaining temporaries are removed.
pub fn persist_all(pending: Vec<Pending>) -> Result<(), String> {
    if pending.len() <= 1 {
        return pending.into_iter().try_for_each(Pending::persist);
    }
    let mut opened = Vec::with_capacity(pending.len());
    for p in pending {
        let file = match p.file {
            Some(f) => f,
            None => File::open(&p.path.tmp).map_err(|e| format!("{}: {e}", p.path.tmp.display()))?,
        };
        opened.push((p.path, file));
    }
    let per_thread = opened.len().div_ceil(SYNC_THREADS);
    std::thread::scope(|scope| {
        let handles: Vec<_> = opened
            .chunks(per_thread)
            .map(|chunk| {
                scope.spawn(move || {
                    chunk.iter().try_for_each(|(path, file)| {
                        file.sync_all().map_err(|e| format!("{}: {e}", path.tmp.display()))
                    })
                })
            })
            .collect();
        handles
            .into_iter()
            .try_for_each(|h| h.join().unwrap_or_else(|_| Err("a file sync panicked".into())))
    })?;
    for (mut path, _) in opened {
        std::fs::rename(&path.tmp, &path.dest)
            .map_err(|e| format!("{}: cannot rename into place: {e}", path.dest.display()))?;
        path.persisted = true;
    }
    Ok(())
}

/// A file being written under a temporary name next to its final path.
pub struct AtomicFile {
    path: TempPath,
    writer: BufWriter<File>,
}

impl AtomicFile {
    /// Creates the temporary file (and the parent folders).
    pub fn create(dest: &Path) -> Result<Self, String> {
        let (path, file) = TempPath::create(dest)?;
        Ok(Self {
            path,
            writer: BufWriter::new(file),
        })
    }

    /// The writer.
    pub fn writer(&mut self) -> &mut BufWriter<File> {
        &mut self.writer
    }

    /// Flushes, syncs and renames the file into place.
    pub fn commit(self) -> Result<(), String> {
        let file = self
            .writer
            .into_inner()
            .map_err(|e| format!("{}: {e}", self.path.tmp.display()))?;
        self.path.persist(file)
    }
}

/// Writes bytes to `dest` atomically.
pub fn write_atomic(dest: &Path, bytes: &[u8]) -> Result<(), String> {
    let mut f = AtomicFile::create(dest)?;
    f.writer()
        .write_all(bytes)
        .map_err(|e| format!("{}: {e}", dest.display()))?;
    f.commit()
}

fn writer_properties(def: &TableDef) -> WriterProperties {
    let metadata = vec![
        KeyValue::new(spindle_schemas::META_TABLE.to_string(), def.name.to_string()),
        KeyValue::new(spindle_schemas::META_VERSION.to_string(), def.version.to_string()),
    ];
    WriterProperties::builder()
        .set_key_value_metadata(Some(metadata))
        .set_compression(Compression::ZSTD(ZstdLevel::try_new(3).expect("valid zstd level")))
        .set_statistics_enabled(EnabledStatistics::Page)
        .set_max_row_group_row_count(Some(ROW_GROUP_ROWS))
        .build()
}

/// A Parquet table being streamed to disk, batch by batch.
pub struct TableWriter {
    writer: ArrowWriter<BufWriter<File>>,
    path: TempPath,
    def: &'static TableDef,
    schema: SchemaRef,
}

impl TableWriter {
    /// Starts writing table `def` to `dest`.
    pub fn create(dest: &Path, def: &'static TableDef) -> Result<Self, String> {
        let (path, file) = TempPath::create(dest)?;
        let schema = Arc::new(def.arrow_schema());
        let writer = ArrowWriter::try_new(BufWriter::new(file), schema.clone(), Some(writer_properties(def)))
            .map_err(|e| format!("{}: {e}", dest.display()))?;
        Ok(Self {
            writer,
            path,
            def,
            schema,
        })
    }

    /// Appends a batch; its columns must match the table definition.
    pub fn write(&mut self, batch: &RecordBatch) -> Result<(), String> {
        let batch = conform(batch, self.def, &self.schema).map_err(|e| format!("table {}: {e}", self.def.name))?;
        self.writer
            .write(&batch)
            .map_err(|e| format!("table {}: {e}", self.def.name))
    }

    /// Finishes the file and renames it into place.
    pub fn finish(self) -> Result<(), String> {
        self.close()?.persist()
    }

    /// Finishes the file under its temporary name, for [`persist_all`].
    pub fn close(self) -> Result<Pending, String> {
        let name = self.def.name;
        let buffered = self.writer.into_inner().map_err(|e| format!("table {name}: {e}"))?;
        let file = buffered.into_inner().map_err(|e| format!("table {name}: {e}"))?;
        Ok(Pending {
            path: self.path,
            file: Some(file),
        })
    }
}

/// Gives a batch exactly the definition's schema (metadata included).
fn conform(batch: &RecordBatch, def: &TableDef, schema: &SchemaRef) -> Result<RecordBatch, String> {
    if batch.num_columns() != def.columns.len() {
        return Err(format!(
            "expected {} columns, got {}",
            def.columns.len(),
            batch.num_columns()
        ));
    }
    RecordBatch::try_new(schema.clone(), batch.columns().to_vec()).map_err(|e| e.to_string())
}

/// Writes a whole table at once.
pub fn write_table(dest: &Path, def: &'static TableDef, batches: &[RecordBatch]) -> Result<(), String> {
    write_table_pending(dest, def, batches)?.persist()
}

/// Writes a whole table under its temporary name, for [`persist_all`].
pub fn write_table_pending(dest: &Path, def: &'static TableDef, batches: &[RecordBatch]) -> Result<Pending, String> {
    let mut w = TableWriter::create(dest, def)?;
    for b in batches {
        w.write(b)?;
    }
    w.close()
}

/// Reads a whole Parquet file (any schema).
pub fn read_parquet(path: &Path) -> Result<Vec<RecordBatch>, String> {
    let file = File::open(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let reader = ParquetRecordBatchReaderBuilder::try_new(file)
        .and_then(|b| b.build())
        .map_err(|e| format!("{}: not a readable Parquet file: {e}", path.display()))?;
    reader
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| format!("{}: {e}", path.display()))
}

/// Infers a table format from a path's extension.
pub fn format_of(path: &Path) -> Option<&'static str> {
    match path.extension()?.to_str()?.to_ascii_lowercase().as_str() {
        "csv" => Some("csv"),
        "json" | "ndjson" | "jsonl" => Some("ndjson"),
        "parquet" | "pq" => Some("parquet"),
        "toml" => Some("toml"),
        "urdf" => Some("urdf"),
        "mcap" => Some("mcap"),
        "uff" | "unv" => Some("uff"),
        "txt" => Some("txt"),
        _ => None,
    }
}

/// Reads an input table and checks it against its definition. Returns one
/// batch with exactly the definition's columns, in its order; extra columns
/// are dropped, missing nullable columns become nulls.
pub fn read_input_table(path: &Path, format: &str, def: &'static TableDef) -> Result<RecordBatch, String> {
    let origin = path.display().to_string();
    let batches = match format {
        "parquet" => read_parquet(path)?,
        "csv" => {
            let text = std::fs::read_to_string(path).map_err(|e| format!("{origin}: {e}"))?;
            read_csv(&origin, &text, def)?
        }
        "ndjson" => {
            let text = std::fs::read_to_string(path).map_err(|e| format!("{origin}: {e}"))?;
            let schema = Arc::new(nullable_schema(def));
            let reader = arrow::json::ReaderBuilder::new(schema)
                .build(Cursor::new(text.into_bytes()))
                .map_err(|e| format!("{origin}: {e}"))?;
            reader
                .collect::<Result<Vec<_>, _>>()
                .map_err(|e| format!("{origin}: {e}"))?
        }
        other => return Err(format!("{origin}: format '{other}' cannot hold table '{}'", def.name)),
    };
    conform_input(&origin, &batches, def, 0)
}

fn nullable_schema(def: &TableDef) -> Schema {
    Schema::new(
        def.columns
            .iter()
            .map(|c| arrow::datatypes::Field::new(c.name, c.ty.arrow(), true))
            .collect::<Vec<_>>(),
    )
}

fn read_csv(origin: &str, text: &str, def: &'static TableDef) -> Result<Vec<RecordBatch>, String> {
    let header = text
        .lines()
        .next()
        .ok_or_else(|| format!("{origin}: empty file, expected a header line"))?;
    let names: Vec<String> = header
        .split(',')
        .map(|h| h.trim().trim_matches('"').to_string())
        .collect();
    let fields: Vec<_> = names
        .iter()
        .map(|n| {
            let ty = def.column(n).map_or(DataType::Utf8, |c| c.ty.arrow());
            arrow::datatypes::Field::new(n, ty, true)
        })
        .collect();
    check_required(origin, def, |name| names.iter().any(|n| n == name))?;
    let reader = arrow::csv::ReaderBuilder::new(Arc::new(Schema::new(fields)))
        .with_header(true)
        .build(Cursor::new(text.as_bytes()))
        .map_err(|e| format!("{origin}: {e}"))?;
    reader
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| format!("{origin}: {}", e.to_string().replace('\n', " ")))
}

fn check_required(origin: &str, def: &TableDef, has: impl Fn(&str) -> bool) -> Result<(), String> {
    for c in def.columns.iter().filter(|c| !c.nullable) {
        if !has(c.name) {
            return Err(format!(
                "{origin}: missing column '{}' ({}), required by table '{}'",
                c.name,
                c.ty.human(),
                def.name
            ));
        }
    }
    Ok(())
}

/// Checks an input schema (e.g. a Parquet file's) against a definition
/// without reading the data.
pub fn check_schema(origin: &str, schema: &Schema, def: &TableDef) -> Result<(), String> {
    check_required(origin, def, |name| schema.field_with_name(name).is_ok())?;
    for c in def.columns {
        if let Ok(field) = schema.field_with_name(c.name) {
            if !compatible(field.data_type(), &c.ty.arrow()) {
                return Err(format!(
                    "{origin}: column '{}' has type {}, expected {}",
                    c.name,
                    field.data_type(),
                    c.ty.human()
                ));
            }
        }
    }
    Ok(())
}

/// Whether `found` casts losslessly enough to `expected`. Other writers name
/// list items differently (pyarrow `element`, polars `LargeList`) and write
/// an all-empty column as type Null; the values are what matters.
fn compatible(found: &DataType, expected: &DataType) -> bool {
    found == expected
        || found == &DataType::Null
        || (expected == &DataType::Float64 && (found.is_integer() || found.is_floating()))
        || (expected == &DataType::Int64 && found.is_integer())
        || (expected == &DataType::Utf8 && matches!(found, DataType::LargeUtf8 | DataType::Utf8View))
        || match (found, expected) {
            (DataType::List(f) | DataType::LargeList(f) | DataType::FixedSizeList(f, _), DataType::List(e)) => {
                f.data_type() != &DataType::Null && compatible(f.data_type(), e.data_type())
            }
            _ => false,
        }
}

/// A list column of any layout as a `List` with nullable items, so that
/// empty items can be found before the cast to required items.
fn list_with_nullable_items(origin: &str, name: &str, col: &ArrayRef) -> Result<ArrayRef, String> {
    let item = match col.data_type() {
        DataType::List(f) | DataType::LargeList(f) | DataType::FixedSizeList(f, _) => f.data_type().clone(),
        _ => return Ok(col.clone()),
    };
    let ty = DataType::List(Arc::new(arrow::datatypes::Field::new("item", item, true)));
    cast(col, &ty).map_err(|e| format!("{origin}: column '{name}': {e}"))
}

/// The first row whose list holds an empty item (items are required).
fn row_with_null_item(column: &dyn Array) -> Option<usize> {
    let list = column.as_any().downcast_ref::<arrow::array::ListArray>()?;
    if list.values().null_count() == 0 {
        return None;
    }
    (0..list.len()).find(|&i| list.is_valid(i) && list.value(i).null_count() > 0)
}

/// Checks input batches against a definition and gives them exactly its
/// columns (see [`read_input_table`]); `first_row` is the file's row number
/// of the first batch's first row, for messages.
pub(crate) fn conform_input(
    origin: &str,
    batches: &[RecordBatch],
    def: &'static TableDef,
    first_row: u64,
) -> Result<RecordBatch, String> {
    let Some(first) = batches.first() else {
        return Ok(RecordBatch::new_empty(Arc::new(def.arrow_schema())));
    };
    let schema = first.schema();
    check_schema(origin, &schema, def)?;
    let all = concat_batches(&schema, batches).map_err(|e| format!("{origin}: {e}"))?;
    let mut columns: Vec<ArrayRef> = Vec::with_capacity(def.columns.len());
    for c in def.columns {
        let column = match all.column_by_name(c.name) {
            Some(col) => {
                let col = list_with_nullable_items(origin, c.name, col)?;
                if let Some(row) = row_with_null_item(col.as_ref()) {
                    return Err(format!(
                        "{origin}: row {}: column '{}' has an empty list item, expected {}",
                        first_row + row as u64 + 1,
                        c.name,
                        c.ty.human()
                    ));
                }
                cast(&col, &c.ty.arrow()).map_err(|e| format!("{origin}: column '{}': {e}", c.name))?
            }
            None => new_null_array(&c.ty.arrow(), all.num_rows()),
        };
        if !c.nullable && column.null_count() > 0 {
            let row = (0..column.len()).find(|&i| column.is_null(i)).unwrap_or(0);
            return Err(format!(
                "{origin}: row {}: column '{}' is empty, expected {}",
                first_row + row as u64 + 1,
                c.name,
                c.ty.human()
            ));
        }
        columns.push(column);
    }
    RecordBatch::try_new(Arc::new(def.arrow_schema()), columns).map_err(|e| format!("{origin}: {e}"))
}

/// Checks a Parquet input table against its definition as [`read_input_table`]
/// does (same messages), a bounded number of rows at a time, keeping none.
pub fn check_parquet_rows(path: &Path, def: &'static TableDef) -> Result<(), String> {
    let origin = path.display().to_string();
    let file = File::open(path).map_err(|e| format!("{origin}: {e}"))?;
    let reader = ParquetRecordBatchReaderBuilder::try_new(file)
        .and_then(|b| b.with_batch_size(CHECK_ROWS).build())
        .map_err(|e| format!("{origin}: not a readable Parquet file: {e}"))?;
    let mut first_row = 0;
    for batch in reader {
        let batch = batch.map_err(|e| format!("{origin}: {e}"))?;
        conform_input(&origin, std::slice::from_ref(&batch), def, first_row)?;
        first_row += batch.num_rows() as u64;
    }
    Ok(())
}

/// Rows per batch of [`check_parquet_rows`].
const CHECK_ROWS: usize = 8192;

/// Reads only the schema of an input table file, for `spindle validate`.
pub fn check_input_file(path: &Path, format: &str, def: &'static TableDef) -> Result<(), String> {
    let origin = path.display().to_string();
    match format {
        "parquet" => {
            let file = File::open(path).map_err(|e| format!("{origin}: {e}"))?;
            let builder = ParquetRecordBatchReaderBuilder::try_new(file)
                .map_err(|e| format!("{origin}: not a readable Parquet file: {e}"))?;
            check_schema(&origin, builder.schema(), def)
        }
        _ => read_input_table(path, format, def).map(|_| ()),
    }
}

#[cfg(test)]
mod tests;
