//! The per-item result cache that makes runs incremental and resumable.
//!
//! An item's key hashes the spindle version, the stage kind, its canonical
//! parameters, the stage seed, the item id and the item's input fingerprint.
//! An entry is a folder `<out_dir>/.spindle-cache/<kind>/<key>/` holding one
//! Arrow IPC file per output table and a `status.json`; it is written under a
//! temporary name and renamed, so an entry either exists whole or not at all
//! and a run killed at any point loses only the items in flight. (Entries
//! are not fsynced: they survive a killed process, and an entry lost to an OS
//! crash is simply recomputed.) The IPC files' buffers are zstd-compressed
//! (Arrow IPC's own codec, marked in each record batch): an entry of an
//! earlier binary, written uncompressed, reads back as it is. A side file is
//! stored once: the output's copy is a hard link to the entry's file (see
//! [`crate::tableio::link_pending`]), and the entry keeps each file's hash,
//! so an output edited in place is never served from the cache again.

use crate::error::{StageError, StageResult};
use crate::registry::ItemOutput;
use arrow::ipc::writer::{FileWriter, IpcWriteOptions};
use arrow::ipc::CompressionType;
use arrow::record_batch::RecordBatch;
use serde::{Deserialize, Serialize};
use std::fs::File;
use std::path::{Path, PathBuf};

/// Folder name of the cache under out_dir.
pub const CACHE_DIR: &str = ".spindle-cache";

/// Version of the entry layout, part of every key: entries of another
/// layout (v1 stored errors as plain strings) are recomputed, never misread.
const LAYOUT: u32 = 2;

/// Marks a temporary entry's name: `.<key>.tmp-<pid>@<host>~<thread>`.
const TMP_MARK: &str = ".tmp-";

/// The cache of one output folder.
#[derive(Debug, Clone)]
pub struct Cache {
    root: PathBuf,
}

#[derive(Serialize, Deserialize)]
struct Status {
    /// Set when the whole item failed.
    failure: Option<StageError>,
    /// Row-level errors of an item that produced output.
    row_errors: Vec<StageError>,
    /// Number of output tables stored.
    tables: usize,
    /// Relative names of the side files stored (as `f<i>.bin`).
    #[serde(default)]
    files: Vec<String>,
    /// The side files' blake3 hashes (hex), checked on load; empty in
    /// entries of earlier binaries.
    #[serde(default)]
    file_hashes: Vec<String>,
}

/// What the cache holds for an item.
pub type CachedResult = StageResult<ItemOutput>;

impl Cache {
    /// The cache's folder.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// The cache under `out_dir`.
    pub fn new(out_dir: &Path) -> Self {
        Self {
            root: out_dir.join(CACHE_DIR),
        }
    }

    /// The key of one item.
    pub fn key(kind: &str, params: &serde_json::Value, seed: u64, item_id: &str, fingerprint: &blake3::Hash) -> String {
        blake3::Hasher::new()
            .update(env!("CARGO_PKG_VERSION").as_bytes())
            .update(b"\0")
            .update(&LAYOUT.to_le_bytes())
            .update(kind.as_bytes())
            .update(b"\0")
            .update(params.to_string().as_bytes())
            .update(b"\0")
            .update(&seed.to_le_bytes())
            .update(item_id.as_bytes())
            .update(b"\0")
            .update(fingerprint.as_bytes())
            .finalize()
            .to_hex()
            .to_string()
    }

    fn entry(&self, kind: &str, key: &str) -> PathBuf {
        self.root.join(kind).join(key)
    }

    /// Where an entry keeps its side file `index`.
    pub fn file_path(&self, kind: &str, key: &str, index: usize) -> PathBuf {
        self.entry(kind, key).join(format!("f{index}.bin"))
    }

    /// Whether an entry exists.
    pub fn contains(&self, kind: &str, key: &str) -> bool {
        self.entry(kind, key).join("status.json").is_file()
    }

    /// Loads an entry; `None` when absent or unreadable (then it is recomputed).
    pub fn load(&self, kind: &str, key: &str) -> Option<CachedResult> {
        let dir = self.entry(kind, key);
        let status: Status = serde_json::from_slice(&std::fs::read(dir.join("status.json")).ok()?).ok()?;
        if let Some(f) = status.failure {
            return Some(Err(f));
        }
        let mut tables = Vec::with_capacity(status.tables);
        for i in 0..status.tables {
            tables.push(read_ipc(&dir.join(format!("t{i}.arrow"))).ok()?);
        }
        let mut files = Vec::with_capacity(status.files.len());
        for (i, name) in status.files.into_iter().enumerate() {
            let bytes = std::fs::read(self.file_path(kind, key, i)).ok()?;
            if status
                .file_hashes
                .get(i)
                .is_some_and(|h| *h != blake3::hash(&bytes).to_hex().as_str())
            {
                return None;
            }
            files.push((name, bytes));
        }
        Some(Ok(ItemOutput {
            tables,
            errors: status.row_errors,
            files,
        }))
    }

    /// Stores an entry atomically. An existing entry is kept unless
    /// `replace` (a `--force` recomputation): shards sharing one out_dir
    /// store the same items of the stages they all compute in full, and a
    /// deterministic result needs no second copy while another shard reads it.
    pub fn store(&self, kind: &str, key: &str, result: &CachedResult, replace: bool) -> Result<(), String> {
        let dest = self.entry(kind, key);
        let parent = dest.parent().expect("entry has a parent");
        std::fs::create_dir_all(parent).map_err(|e| format!("{}: {e}", parent.display()))?;
        let thread = format!("{:?}", std::thread::current().id());
        let thread: String = thread.chars().filter(char::is_ascii_digit).collect();
        let tmp = parent.join(format!(".{key}{TMP_MARK}{}~{thread}", crate::tableio::process_tag()));
        let _ = std::fs::remove_dir_all(&tmp);
        std::fs::create_dir(&tmp).map_err(|e| format!("{}: {e}", tmp.display()))?;
        let status = match result {
            Ok(out) => {
                for (i, batch) in out.tables.iter().enumerate() {
                    write_ipc(&tmp.join(format!("t{i}.arrow")), batch)?;
                }
                for (i, (_, bytes)) in out.files.iter().enumerate() {
                    let path = tmp.join(format!("f{i}.bin"));
                    std::fs::write(&path, bytes).map_err(|e| format!("{}: {e}", path.display()))?;
                }
                Status {
                    failure: None,
                    row_errors: out.errors.clone(),
                    tables: out.tables.len(),
                    files: out.files.iter().map(|(n, _)| n.clone()).collect(),
                    file_hashes: out
                        .files
                        .iter()
                        .map(|(_, b)| blake3::hash(b).to_hex().to_string())
                        .collect(),
                }
            }
            Err(f) => Status {
                failure: Some(f.clone()),
                row_errors: Vec::new(),
                tables: 0,
                files: Vec::new(),
                file_hashes: Vec::new(),
            },
        };
        let json = serde_json::to_vec(&status).map_err(|e| e.to_string())?;
        std::fs::write(tmp.join("status.json"), json).map_err(|e| format!("{}: {e}", tmp.display()))?;
        if dest.exists() {
            if !replace {
                return std::fs::remove_dir_all(&tmp).map_err(|e| format!("{}: {e}", tmp.display()));
            }
            std::fs::remove_dir_all(&dest).map_err(|e| format!("{}: {e}", dest.display()))?;
        }
        std::fs::rename(&tmp, &dest).map_err(|e| format!("{}: {e}", dest.display()))
    }

    /// Removes leftovers of killed runs (temporary entries), but not those
    /// of runs still going (other shards writing to the same out_dir).
    pub fn sweep_temporaries(&self) {
        let Ok(kinds) = std::fs::read_dir(&self.root) else {
            return;
        };
        for kind in kinds.flatten() {
            let Ok(entries) = std::fs::read_dir(kind.path()) else {
                continue;
            };
            for e in entries.flatten() {
                let name = e.file_name().to_string_lossy().into_owned();
                let Some((_, owner)) = name.split_once(TMP_MARK) else {
                    continue;
                };
                let tag = owner.split('~').next().unwrap_or_default();
                let age = e
                    .metadata()
                    .and_then(|m| m.modified())
                    .ok()
                    .and_then(|t| t.elapsed().ok())
                    .unwrap_or_default();
                if crate::tableio::temporary_is_stale(tag, age) {
                    let _ = std::fs::remove_dir_all(e.path());
                }
            }
        }
    }
}

fn write_ipc(path: &Path, batch: &RecordBatch) -> Result<(), String> {
    let file = File::create(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let options = IpcWriteOptions::default()
        .try_with_compression(Some(CompressionType::ZSTD))
        .map_err(|e| e.to_string())?;
    let mut w = FileWriter::try_new_with_options(file, &batch.schema(), options).map_err(|e| e.to_string())?;
    w.write(batch).map_err(|e| e.to_string())?;
    w.finish().map_err(|e| e.to_string())
}

fn read_ipc(path: &Path) -> Result<RecordBatch, String> {
    let file = File::open(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let reader = arrow::ipc::reader::FileReader::try_new(file, None).map_err(|e| format!("{}: {e}", path.display()))?;
    let schema = reader.schema();
    let batches: Vec<RecordBatch> = reader
        .collect::<Result<_, _>>()
        .map_err(|e| format!("{}: {e}", path.display()))?;
    arrow::compute::concat_batches(&schema, &batches).map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn storing_again_replaces_the_entry_only_when_asked() {
        let dir = tempfile::tempdir().unwrap();
        let cache = Cache::new(dir.path());
        cache.store("k", "key", &Err("first".into()), true).unwrap();
        cache.store("k", "key", &Err("second".into()), true).unwrap();
        match cache.load("k", "key") {
            Some(Err(m)) => assert_eq!(m.message, "second"),
            _ => panic!("entry present"),
        }
        cache.store("k", "key", &Err("third".into()), false).unwrap();
        assert!(
            matches!(cache.load("k", "key"), Some(Err(m)) if m.message == "second"),
            "kept"
        );
    }

    #[test]
    fn typed_errors_come_back_with_their_location() {
        let dir = tempfile::tempdir().unwrap();
        let cache = Cache::new(dir.path());
        let error = StageError::input("t.parquet: row 2: field 'x': is empty")
            .file("t.parquet")
            .row(2)
            .field("x");
        let out = ItemOutput {
            errors: vec![error.clone()],
            ..ItemOutput::default()
        };
        cache.store("k", "rows", &Ok(out), false).unwrap();
        cache.store("k", "whole", &Err(error.clone()), false).unwrap();
        assert!(matches!(cache.load("k", "rows"), Some(Ok(o)) if o.errors == [error.clone()]));
        assert_eq!(cache.load("k", "whole").and_then(Result::err), Some(error));
    }

    /// A table of `n` rows that compresses well (repeated values), as an item's output.
    fn output(n: usize) -> ItemOutput {
        use arrow::array::{Float64Array, StringArray};
        use arrow::datatypes::{DataType, Field, Schema};
        use std::sync::Arc;
        let schema = Schema::new(vec![
            Field::new("part", DataType::Utf8, false),
            Field::new("time_s", DataType::Float64, true),
        ]);
        let batch = RecordBatch::try_new(
            Arc::new(schema),
            vec![
                Arc::new(StringArray::from(vec!["fam000_v000"; n])),
                Arc::new(Float64Array::from((0..n).map(|i| (i % 7) as f64).collect::<Vec<_>>())),
            ],
        )
        .unwrap();
        ItemOutput {
            tables: vec![batch],
            ..ItemOutput::default()
        }
    }

    /// An IPC file as binaries before compression wrote it.
    fn write_uncompressed(path: &Path, batch: &RecordBatch) {
        let mut w = FileWriter::try_new(File::create(path).unwrap(), &batch.schema()).unwrap();
        w.write(batch).unwrap();
        w.finish().unwrap();
    }

    #[test]
    fn tables_are_stored_compressed_and_read_back_equal() {
        let dir = tempfile::tempdir().unwrap();
        let cache = Cache::new(dir.path());
        let out = output(10_000);
        cache.store("k", "key", &Ok(out.clone()), false).unwrap();
        let stored = std::fs::metadata(dir.path().join(CACHE_DIR).join("k/key/t0.arrow"))
            .unwrap()
            .len();
        let plain = dir.path().join("plain.arrow");
        write_uncompressed(&plain, &out.tables[0]);
        let plain = std::fs::metadata(&plain).unwrap().len();
        assert!(stored * 5 < plain, "{stored} bytes stored, {plain} uncompressed");
        assert!(matches!(cache.load("k", "key"), Some(Ok(o)) if o.tables == out.tables));
    }

    #[test]
    fn an_uncompressed_entry_of_an_earlier_binary_reads_back() {
        let dir = tempfile::tempdir().unwrap();
        let cache = Cache::new(dir.path());
        let out = output(100);
        cache.store("k", "key", &Ok(out.clone()), false).unwrap();
        write_uncompressed(&dir.path().join(CACHE_DIR).join("k/key/t0.arrow"), &out.tables[0]);
        assert!(matches!(cache.load("k", "key"), Some(Ok(o)) if o.tables == out.tables));
    }
}
