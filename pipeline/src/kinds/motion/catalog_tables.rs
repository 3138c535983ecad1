//! `catalog_tables`: writes a part catalog as the catalog's Parquet tables
//! (`catalog_parts`, `catalog_obstacles`, `catalog_tasks`,
//! `catalog_connections`, `catalog_homes`), the form machines read and
//! write; one item per part. The stage's out_dir is then a catalog: a
//! source `{ path = "<out_dir>", format = "parquet" }` feeds it to
//! `movement_costs` (copy any STL meshes next to the tables, where their
//! paths now resolve).

use crate::data::{input, Fingerprint};
use crate::error::{StageError, StageResult};
use crate::io::catalog::{self, TABLES};
use crate::registry::{DataKind, InputSpec, Item, ItemOutput, PrepareContext, PreparedStage, StageKind};

/// The `catalog_tables` kind.
pub struct CatalogTables;

static INPUTS: &[InputSpec] = &[InputSpec {
    name: "parts",
    data: DataKind::Catalog,
    optional: false,
    doc: "a folder of per-part TOML files, or of catalog tables",
    shard: crate::registry::Sharding::PerItem,
}];

impl StageKind for CatalogTables {
    fn name(&self) -> &'static str {
        "catalog_tables"
    }
    fn summary(&self) -> &'static str {
        "a part catalog as Parquet tables (parts, obstacles, tasks, connections, homes), the machine form of the per-part TOML files"
    }
    fn inputs(&self) -> &'static [InputSpec] {
        INPUTS
    }
    fn outputs(&self) -> &'static [&'static str] {
        &TABLES
    }
    fn params_schema(&self) -> serde_json::Value {
        serde_json::json!({"type": "object", "properties": {}, "additionalProperties": false})
    }
    fn check_params(&self, raw: &toml::Table) -> StageResult<serde_json::Value> {
        match raw.keys().next() {
            Some(k) => Err(StageError::params(format!(
                "unknown field `{k}`, kind 'catalog_tables' takes no parameters"
            ))),
            None => Ok(serde_json::json!({})),
        }
    }
    fn prepare(&self, ctx: &PrepareContext) -> StageResult<Box<dyn PreparedStage>> {
        let entries = catalog::load(input(ctx.inputs, "parts")?, "parts")?;
        let items = entries
            .iter()
            .map(|e| Item {
                id: e.id.clone(),
                fingerprint: match &e.part {
                    Ok(p) => p.fingerprint,
                    Err(e) => Fingerprint::new().bytes(e.message.as_bytes()).finish(),
                },
            })
            .collect();
        Ok(Box::new(Prepared { items, entries }))
    }
}

struct Prepared {
    items: Vec<Item>,
    entries: Vec<catalog::CatalogEntry>,
}

impl PreparedStage for Prepared {
    fn items(&self) -> &[Item] {
        &self.items
    }

    fn run_item(&self, index: usize) -> StageResult<ItemOutput> {
        let part = self.entries[index].part.as_ref().map_err(Clone::clone)?;
        Ok(ItemOutput {
            tables: catalog::part_rows(&part.part)?,
            errors: Vec::new(),
            files: Vec::new(),
        })
    }
}
