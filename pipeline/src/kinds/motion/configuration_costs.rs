//! `configuration_costs`: for every part of a catalog, every task's candidate
//! configurations (a tool angle of the full-turn grid of step `step_deg` x an
//! IK branch, collision-free at the task) and the direct joint move between
//! every configuration pair of every two tasks with the planner's collision
//! verdict (`spindle_motion::costs::configuration_costs`), for
//! configuration-consistent sequencing (the generalized TSP, beyond the
//! thesis): a `sequence` stage wired to `config_costs` picks one
//! configuration per task and takes only collision-free legs.
//!
//! Inputs are those of `movement_costs` (parts, robot, and `forces` /
//! `stiffness` for the `compliance` option). With the option, `limit` drops
//! the configurations above the limit and `weigh` prices them
//! (`penalty_s`), exactly as in `movement_costs`; `ignore` only reports the
//! normal deflections. Of the planner's parameters the kind takes those that
//! shape a direct move and its check (`law`, `default_accel_per_s`, `tool`,
//! `check_step_deg`, `safety_margin_mm`, `self_collision`, `link_radius_mm`);
//! the others choose among planners and have no effect here, so they are
//! rejected.
//!
//! Outputs: `config_costs` (every configuration pair of every task pair,
//! colliding ones with `feasible = false`) and `task_configurations`. A task
//! without a single configuration has no rows in either; a row-level error
//! names it, and the sequence goes on without it.

use super::compliance_option::ComplianceOption;
use super::movement_costs::{joints_column, merged_schema, one_line, partition_params, CatalogStage, INPUTS};
use crate::error::{ErrorKind, StageError, StageResult};
use crate::kinds::batch;
use crate::registry::{
    canonical_pair, pair_from, parse_params, schema_of, InputSpec, Item, ItemOutput, PrepareContext, PreparedStage,
    StageKind,
};
use arrow::array::{ArrayRef, BooleanArray, Float64Array, Int64Array, RecordBatch, StringArray};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use spindle_motion::costs::{configuration_costs, ConfigCosts};
use spindle_motion::params::MotionParams;
use spindle_motion::scene::mounted;
use std::collections::BTreeMap;
use std::sync::Arc;

/// The `configuration_costs` kind.
pub struct ConfigurationCosts;

/// The planner parameters that shape a direct move and its collision check.
const PLANNER_KEYS: &[&str] = &[
    "law",
    "default_accel_per_s",
    "tool",
    "check_step_deg",
    "safety_margin_mm",
    "self_collision",
    "link_radius_mm",
];

/// The kind's own parameters, beside the planner keys it shares with `movement_costs`.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
struct OwnParams {
    /// Step of the full-turn tool-angle grid [deg], in (0, 360]: each grid angle times each IK branch collision-free at the task is one configuration.
    #[serde(default = "default_step_deg")]
    step_deg: f64,
    /// Compliance-aware configurations, as in movement_costs: { policy = "ignore" | "limit" | "weigh", max_normal_mm, s_per_mm, force_n, equivalent_radius_mm, stiffness_n_m_per_rad, compliant_joints }.
    compliance: Option<ComplianceOption>,
}

fn default_step_deg() -> f64 {
    30.0
}

/// Splits a stage entry into the planner's parameters and the kind's own,
/// each parsed strictly; a planner key without effect here is an error.
fn split_params(raw: &toml::Table) -> Result<(MotionParams, OwnParams), String> {
    let (planner, mine): (_, OwnParams) = partition_params(raw)?;
    if let Some(k) = planner.keys().find(|k| !PLANNER_KEYS.contains(&k.as_str())) {
        return Err(format!(
            "parameter '{k}' has no effect on configuration_costs (direct moves on the step_deg grid); it takes step_deg, compliance, {}",
            PLANNER_KEYS.join(", ")
        ));
    }
    let step = mine.step_deg;
    if !(step.is_finite() && step > 0.0 && step <= 360.0) {
        return Err(format!("step_deg must be in (0, 360] (got {step})"));
    }
    if let Some(c) = &mine.compliance {
        c.check()?;
    }
    Ok((parse_params(&planner)?, mine))
}

impl StageKind for ConfigurationCosts {
    fn name(&self) -> &'static str {
        "configuration_costs"
    }
    fn summary(&self) -> &'static str {
        "every task's grid configurations (tool angle x IK branch) and the direct move between every two of them with its collision verdict, for configuration-consistent sequencing (beyond the thesis)"
    }
    fn inputs(&self) -> &'static [InputSpec] {
        INPUTS
    }
    fn outputs(&self) -> &'static [&'static str] {
        &["config_costs", "task_configurations"]
    }
    fn params_schema(&self) -> serde_json::Value {
        merged_schema(schema_of::<OwnParams>(), Some(PLANNER_KEYS))
    }
    fn check_params(&self, raw: &toml::Table) -> StageResult<serde_json::Value> {
        let (params, own) = split_params(raw)?;
        canonical_pair(&params, &own, Some(PLANNER_KEYS))
    }
    fn prepare(&self, ctx: &PrepareContext) -> StageResult<Box<dyn PreparedStage>> {
        let (params, own): (MotionParams, OwnParams) = pair_from(ctx.params)?;
        Ok(Box::new(Prepared {
            catalog: CatalogStage::prepare(ctx, own.compliance)?,
            params,
            step_deg: own.step_deg,
        }))
    }
}

struct Prepared {
    catalog: CatalogStage,
    params: MotionParams,
    step_deg: f64,
}

impl PreparedStage for Prepared {
    fn items(&self) -> &[Item] {
        &self.catalog.items
    }

    fn run_item(&self, index: usize) -> StageResult<ItemOutput> {
        let item = self.catalog.resolve(index)?;
        let (part, resolved) = (item.part, &item.resolved);
        let model = &self.catalog.robot.model;
        let costs = configuration_costs(resolved, model, &self.params, self.step_deg, item.steering())
            .map_err(|e| one_line(&e))?;
        let task_index: BTreeMap<&str, usize> = resolved
            .tasks
            .iter()
            .enumerate()
            .map(|(i, t)| (t.id.0.as_str(), i))
            .collect();
        let deflections = match &item.penalty {
            Some(p) => {
                let mounted = mounted(model, resolved).map_err(|e| format!("part {}: {e}", part.id.0))?;
                Some(
                    costs
                        .configs
                        .iter()
                        .map(|k| p.normal_deflection_m(&mounted, task_index[k.task.as_str()], &k.joints_rad))
                        .collect::<Vec<_>>(),
                )
            }
            None => None,
        };
        let angles = (360.0 / self.step_deg).round().max(1.0);
        let admissible = if item.steering().is_some() {
            " admissible under the compliance option"
        } else {
            ""
        };
        let errors = resolved
            .tasks
            .iter()
            .filter(|t| !costs.configs.iter().any(|k| k.task == t.id.0))
            .map(|t| {
                StageError::new(ErrorKind::Compute, format!(
                    "task {}: no configuration collision-free at the task{admissible} at any of the {angles} tool angles (step {} deg); it has no config_costs rows",
                    t.id.0, self.step_deg
                ))
            })
            .collect();
        Ok(ItemOutput {
            tables: tables(&costs, deflections.as_deref())?,
            errors,
            files: Vec::new(),
        })
    }
}

/// The output batches; `deflections` are the configurations' normal
/// deflections (compliance option), in configuration order.
fn tables(c: &ConfigCosts, deflections: Option<&[Option<f64>]>) -> Result<Vec<RecordBatch>, String> {
    let part = |n: usize| -> ArrayRef { Arc::new(StringArray::from(vec![c.part_id.as_str(); n])) };
    let penalty: BTreeMap<(&str, u32), f64> = c
        .configs
        .iter()
        .map(|k| ((k.task.as_str(), k.index), k.penalty_s))
        .collect();
    let l = &c.legs;
    let legs = batch(
        "config_costs",
        vec![
            part(l.len()),
            Arc::new(StringArray::from_iter_values(l.iter().map(|x| x.task_a.as_str()))),
            Arc::new(StringArray::from_iter_values(l.iter().map(|x| x.task_b.as_str()))),
            Arc::new(Int64Array::from_iter_values(l.iter().map(|x| i64::from(x.config_a)))),
            Arc::new(Int64Array::from_iter_values(l.iter().map(|x| i64::from(x.config_b)))),
            Arc::new(Float64Array::from_iter_values(l.iter().map(|x| x.time_s))),
            Arc::new(Float64Array::from_iter_values(l.iter().map(|x| {
                0.5 * (penalty[&(x.task_a.as_str(), x.config_a)] + penalty[&(x.task_b.as_str(), x.config_b)])
            }))),
            Arc::new(BooleanArray::from_iter(l.iter().map(|x| Some(!x.collides)))),
        ],
    )?;
    let k = &c.configs;
    let configs = batch(
        "task_configurations",
        vec![
            part(k.len()),
            Arc::new(StringArray::from_iter_values(k.iter().map(|x| x.task.as_str()))),
            Arc::new(Int64Array::from_iter_values(k.iter().map(|x| i64::from(x.index)))),
            Arc::new(Float64Array::from_iter_values(k.iter().map(|x| x.theta_rad))),
            Arc::new(StringArray::from_iter_values(k.iter().map(|x| x.branch.as_str()))),
            joints_column(k.iter().map(|x| &x.joints_rad)),
            Arc::new(Float64Array::from_iter_values(k.iter().map(|x| x.penalty_s))),
            Arc::new(Float64Array::from_iter(
                (0..k.len()).map(|i| deflections.and_then(|d| d[i])),
            )),
        ],
    )?;
    Ok(vec![legs, configs])
}
