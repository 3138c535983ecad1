use super::*;
use crate::error::ErrorKind;
use crate::registry::{InputSpec, PrepareContext, PreparedStage, Sharding};

/// A test kind reading and writing the `errors` table, so stages can be
/// wired in any shape (cycles too): `relay` reads its input `x` per
/// item, `gather` its input `all` whole; `cheap` says whether shards may
/// repeat it.
struct Fake {
    name: &'static str,
    inputs: &'static [InputSpec],
    cheap: bool,
}

const fn input(name: &'static str, shard: Sharding) -> InputSpec {
    InputSpec {
        name,
        data: DataKind::Table("errors"),
        optional: false,
        doc: "anything",
        shard,
    }
}

const fn fake(name: &'static str, inputs: &'static [InputSpec], cheap: bool) -> Fake {
    Fake { name, inputs, cheap }
}

static PER_ITEM: [InputSpec; 1] = [input("x", Sharding::PerItem)];
static WHOLE: [InputSpec; 1] = [input("all", Sharding::Whole)];
static FAKES: [Fake; 4] = [
    fake("relay", &PER_ITEM, false),
    fake("cheap_relay", &PER_ITEM, true),
    fake("gather", &WHOLE, false),
    fake("cheap_gather", &WHOLE, true),
];

impl StageKind for Fake {
    fn name(&self) -> &'static str {
        self.name
    }
    fn summary(&self) -> &'static str {
        "test kind"
    }
    fn inputs(&self) -> &'static [InputSpec] {
        self.inputs
    }
    fn outputs(&self) -> &'static [&'static str] {
        &["errors"]
    }
    fn params_schema(&self) -> serde_json::Value {
        serde_json::Value::Null
    }
    fn check_params(&self, _raw: &toml::Table) -> crate::error::StageResult<serde_json::Value> {
        Ok(serde_json::Value::Null)
    }
    fn prepare(&self, _ctx: &PrepareContext) -> crate::error::StageResult<Box<dyn PreparedStage>> {
        Err("not run in tests".into())
    }
    fn cheap_to_replicate(&self) -> bool {
        self.cheap
    }
}

fn plan_text(text: &str) -> Result<Plan, Vec<StageError>> {
    let file = Path::new("p.toml");
    let raw = config::parse(file, text)?;
    let kinds: Vec<&'static dyn StageKind> = FAKES.iter().map(|k| k as &'static dyn StageKind).collect();
    plan(file, Path::new("."), raw, String::new(), &kinds)
}

/// a -> b (kind `relay`) -> c (kind `reader`, reading b whole), and d
/// (kind `relay`) reading b per item.
fn chain(relay: &str, reader: &str) -> Plan {
    let text = format!(
        r#"
[pipeline]
name = "c"
out_dir = "o"
[sources]
s = {{ path = "Cargo.toml", format = "parquet" }}
[[stage]]
id = "a"
kind = "{relay}"
inputs = {{ x = "s" }}
outputs = {{ errors = "ea" }}
[[stage]]
id = "b"
kind = "{relay}"
inputs = {{ x = "a" }}
outputs = {{ errors = "eb" }}
[[stage]]
id = "c"
kind = "{reader}"
inputs = {{ all = "b" }}
outputs = {{ errors = "ec" }}
[[stage]]
id = "d"
kind = "{relay}"
inputs = {{ x = "b" }}
outputs = {{ errors = "ed" }}
"#
    );
    plan_text(&text).expect("plans")
}

#[test]
fn a_table_read_whole_is_computed_in_full_with_its_upstream() {
    let plan = chain("relay", "gather");
    let refused = shard_scopes(&plan).expect_err("relay is per-part work");
    assert_eq!(refused.len(), 2, "b and a, each named with the input: {refused:?}");
    assert!(
        refused
            .iter()
            .all(|e| e.contains("stage 'c' input 'all' reads table 'errors' whole")),
        "{refused:?}"
    );
    assert!(refused[0].contains("stage 'a' (kind 'relay') in full"), "{refused:?}");
    assert!(
        refused[1].contains("run 'b' in a pipeline of its own without --shard"),
        "{refused:?}"
    );

    let cheap = chain("cheap_relay", "gather");
    let scopes = shard_scopes(&cheap).expect("cheap kinds are repeated in every shard");
    let ids: Vec<_> = cheap.stages.iter().map(|s| s.id.as_str()).collect();
    assert_eq!(ids, ["a", "b", "c", "d"]);
    assert_eq!(scopes[2], Scope::Split);
    assert_eq!(scopes[3], Scope::Split);
    assert_eq!(
        scopes[1],
        Scope::Full {
            needed_by: vec!["c.all reads it whole".into()]
        }
    );
    assert_eq!(
        scopes[0],
        Scope::Full {
            needed_by: vec!["b.x (in full)".into()]
        }
    );
    let text = describe_shards(&cheap, &scopes, 1, 4);
    assert!(text.contains("in full in every shard (c.all reads it whole)"), "{text}");
    assert!(
        text.contains("shard=1/part-0.parquet, manifest-shard-1-of-4.json"),
        "{text}"
    );
}

#[test]
fn cycle_is_named() {
    let text = r#"
[pipeline]
name = "c"
out_dir = "o"
[[stage]]
id = "a"
kind = "relay"
inputs = { x = "c" }
outputs = { errors = "ea" }
[[stage]]
id = "b"
kind = "relay"
inputs = { x = "a" }
outputs = { errors = "eb" }
[[stage]]
id = "c"
kind = "relay"
inputs = { x = "b" }
outputs = { errors = "ec" }
"#;
    let errors = plan_text(text).err().expect("a cycle is an error");
    assert_eq!(errors.len(), 1, "{errors:?}");
    assert!(
        errors[0].message.contains("stages form a cycle: a -> b -> c -> a"),
        "{}",
        errors[0]
    );
}

#[test]
fn order_follows_dependencies_then_file_order() {
    let text = r#"
[pipeline]
name = "c"
out_dir = "o"
[sources]
s = { path = "Cargo.toml", format = "parquet" }
[[stage]]
id = "late"
kind = "relay"
inputs = { x = "early" }
outputs = { errors = "e1" }
[[stage]]
id = "early"
kind = "relay"
inputs = { x = "s" }
outputs = { errors = "e2" }
"#;
    let plan = plan_text(text).expect("plans");
    let ids: Vec<_> = plan.stages.iter().map(|s| s.id.as_str()).collect();
    assert_eq!(ids, ["early", "late"]);
}

#[test]
fn output_collisions_are_rejected() {
    let text = r#"
[pipeline]
name = "c"
out_dir = "o"
[sources]
s = { path = "Cargo.toml", format = "parquet" }
[[stage]]
id = "a"
kind = "relay"
inputs = { x = "s" }
outputs = { errors = "same" }
[[stage]]
id = "b"
kind = "relay"
inputs = { x = "s" }
outputs = { errors = "same" }
"#;
    let errors = plan_text(text).err().expect("collision");
    assert_eq!(
        errors[0].message,
        "p.toml: stage 'b' field 'outputs': stage 'a' also writes 'same'; rename one with outputs = { errors = \"new_name\" }"
    );
    assert_eq!(
        (
            errors[0].kind,
            errors[0].file.as_deref(),
            errors[0].field.as_deref(),
            errors[0].row
        ),
        (ErrorKind::Pipeline, Some("p.toml"), Some("stage.b.outputs"), Some(12)),
        "the key path and the line of stage b's entry"
    );
}
