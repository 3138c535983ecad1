//! Self-description generated from the registry: the pipeline file's JSON
//! Schema (`spindle schema pipeline`) and the stage listing (`spindle stages`).

use crate::config::{PipelineSection, SourceSpec};
use crate::registry::{self, StageKind};
use serde_json::{json, Map, Value};

/// The JSON Schema of a pipeline file, with one variant per stage kind.
pub fn pipeline_schema() -> Value {
    let mut defs = Map::new();
    let mut take = |mut schema: Value| -> Value {
        if let Some(Value::Object(d)) = schema.as_object_mut().and_then(|o| o.remove("$defs")) {
            defs.extend(d);
        }
        if let Some(o) = schema.as_object_mut() {
            o.remove("$schema");
        }
        schema
    };
    let pipeline = take(registry::schema_of::<PipelineSection>());
    let source = take(registry::schema_of::<SourceSpec>());
    let variants: Vec<Value> = registry::kinds()
        .into_iter()
        .map(|k| stage_variant(k, &mut take))
        .collect();
    json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "spindle pipeline file",
        "type": "object",
        "additionalProperties": false,
        "required": ["pipeline"],
        "properties": {
            "pipeline": pipeline,
            "sources": {"type": "object", "additionalProperties": source},
            "stage": {"type": "array", "items": {"oneOf": variants}},
        },
        "$defs": defs,
    })
}

fn stage_variant(kind: &dyn StageKind, take: &mut dyn FnMut(Value) -> Value) -> Value {
    let params = take(kind.params_schema());
    let mut properties = params
        .get("properties")
        .and_then(Value::as_object)
        .cloned()
        .unwrap_or_default();
    let input_props: Map<String, Value> = kind
        .inputs()
        .iter()
        .map(|i| {
            (
                i.name.to_string(),
                json!({"type": "string", "description": format!("{} ({})", i.doc, i.data.describe())}),
            )
        })
        .collect();
    let required_inputs: Vec<&str> = kind.inputs().iter().filter(|i| !i.optional).map(|i| i.name).collect();
    let output_props: Map<String, Value> = kind
        .outputs()
        .iter()
        .map(|o| {
            (
                o.to_string(),
                json!({"type": "string", "description": "file stem for this table"}),
            )
        })
        .collect();
    properties.insert("id".into(), json!({"type": "string", "pattern": "^[A-Za-z0-9_-]+$"}));
    properties.insert(
        "kind".into(),
        json!({"const": kind.name(), "description": kind.summary()}),
    );
    properties.insert(
        "inputs".into(),
        json!({"type": "object", "properties": input_props, "required": required_inputs, "additionalProperties": false}),
    );
    properties.insert(
        "outputs".into(),
        json!({"type": "object", "properties": output_props, "additionalProperties": false}),
    );
    json!({
        "type": "object",
        "title": kind.name(),
        "description": kind.summary(),
        "required": ["id", "kind", "inputs"],
        "properties": properties,
        "additionalProperties": false,
    })
}

/// A human listing of every stage kind: inputs, outputs and parameters.
pub fn stages_text() -> String {
    let mut out = String::new();
    for kind in registry::kinds() {
        out.push_str(&format!("{}\n  {}\n  inputs:\n", kind.name(), kind.summary()));
        for i in kind.inputs() {
            let opt = if i.optional { ", optional" } else { "" };
            out.push_str(&format!("    {:14} {}{opt}: {}\n", i.name, i.data.describe(), i.doc));
        }
        out.push_str(&format!("  outputs: {}\n", kind.outputs().join(", ")));
        let schema = kind.params_schema();
        let props = schema
            .get("properties")
            .and_then(Value::as_object)
            .cloned()
            .unwrap_or_default();
        if props.is_empty() {
            out.push_str("  parameters: none\n");
        } else {
            out.push_str("  parameters:\n");
            for (name, p) in props {
                let default = p.get("default").map(|d| format!(" (default {d})")).unwrap_or_default();
                // Doc comments wrap over several lines; the listing gives one line per parameter.
                let doc = p.get("description").and_then(Value::as_str).unwrap_or("");
                let doc = doc.split_whitespace().collect::<Vec<_>>().join(" ");
                out.push_str(&format!("    {name:18}{default} {doc}\n"));
            }
        }
        out.push('\n');
    }
    out
}

/// The stage listing as JSON.
pub fn stages_json() -> Value {
    Value::Array(
        registry::kinds()
            .into_iter()
            .map(|k| {
                json!({
                    "kind": k.name(),
                    "summary": k.summary(),
                    "inputs": k.inputs().iter().map(|i| json!({
                        "name": i.name, "data": i.data.describe(), "optional": i.optional, "doc": i.doc,
                    })).collect::<Vec<_>>(),
                    "outputs": k.outputs(),
                    "parameters": k.params_schema(),
                })
            })
            .collect(),
    )
}
