//! `underactuated`: the planar arm with a passive spring joint against its
//! locked 2-DOF equivalent, thesis 5.4 and Appendix A.2 (Tables 15-17 as
//! defaults): natural frequencies vs q2 (eq. 54, Figure 75), flat
//! point-to-point moves (eq. 55-57, Figures 71-74), forced responses and the
//! active modes' peak reduction (Figures 76-77), with the crate's SVG plots
//! as side files.
//!
//! No inputs. The work is split into items so the expensive part, the
//! integrated frequency sweeps, runs one rest configuration per worker:
//! item `curve_and_moves` (Figure 75 and the PTP moves) and one item
//! `response_q2_<deg>` per entry of `response_q2_deg`.

use crate::data::Fingerprint;
use crate::error::{ErrorKind, StageError, StageResult};
use crate::kinds::batch;
use crate::registry::{
    params_from, parse_params, schema_of, InputSpec, Item, ItemOutput, PrepareContext, PreparedStage, StageKind,
};
use arrow::array::{ArrayRef, Float64Array, Int64Array, RecordBatch, StringArray};
use spindle_mechanics::flatness::{ptp_moves, TrajectorySample};
use spindle_mechanics::response::{active_peak_reduction, sweep, sweep_frequencies, PeakReductionRow, ResponseRow};
use spindle_mechanics::underactuated::{natural_frequencies_hz, run, NaturalFrequencyRow, UnderactuatedParams};
use spindle_mechanics::{plots, ArmSystem};
use std::sync::Arc;

/// The `underactuated` kind.
pub struct Underactuated;

/// Parameters (defaults: thesis Tables 15-17 and the figures' ranges): the
/// stage crate's own type, whose JSON Schema the crate derives.
type Params = UnderactuatedParams;

/// Every parameter check, by the stage crate's own validation; the first
/// problem as one line naming its section and field. Costs one curve and the
/// PTP moves (milliseconds), not the sweeps.
fn check(p: &Params) -> Result<(), String> {
    // The crate names the links it builds (links[1].mass_kg); name the
    // parameters as written instead.
    for (field, values) in [("masses_kg", p.arm.masses_kg), ("lengths_m", p.arm.lengths_m)] {
        if let Some((i, v)) = values.iter().enumerate().find(|(_, v)| !(v.is_finite() && **v > 0.0)) {
            return Err(format!("arm: {field}[{i}] must be finite and > 0 (got {v})"));
        }
    }
    let ua = p.arm.underactuated().map_err(|e| format!("arm: {e}"))?;
    let fa = p.arm.fully_actuated().map_err(|e| format!("arm: {e}"))?;
    ptp_moves(&ua, &fa, &p.ptp).map_err(|e| format!("ptp: {e}"))?;
    distinct("ptp: t_f_s", &p.ptp.t_f_s)?;
    sweep_frequencies(&[], &p.sweep).map_err(|e| format!("sweep: {e}"))?;
    if let Some(v) = p.response_q2_deg.iter().find(|v| !v.is_finite()) {
        return Err(format!("response_q2_deg: {v} is not a finite angle"));
    }
    distinct("response_q2_deg", &p.response_q2_deg)?;
    run(&UnderactuatedParams {
        response_q2_deg: Vec::new(),
        ..p.clone()
    })
    .map(|_| ())
    .map_err(|e| e.to_string())
}

fn distinct(field: &str, values: &[f64]) -> Result<(), String> {
    for (i, v) in values.iter().enumerate() {
        if values[..i].contains(v) {
            return Err(format!("{field}: {v} is given twice"));
        }
    }
    Ok(())
}

impl StageKind for Underactuated {
    fn name(&self) -> &'static str {
        "underactuated"
    }
    fn summary(&self) -> &'static str {
        "planar arm with a passive spring joint vs its locked 2-DOF equivalent: natural frequencies, flat PTP moves, forced responses (thesis 5.4, App. A.2)"
    }
    fn inputs(&self) -> &'static [InputSpec] {
        &[]
    }
    fn outputs(&self) -> &'static [&'static str] {
        &[
            "natural_frequencies",
            "ptp_trajectories",
            "forced_response",
            "peak_reduction",
        ]
    }
    fn params_schema(&self) -> serde_json::Value {
        schema_of::<Params>()
    }
    fn check_params(&self, raw: &toml::Table) -> StageResult<serde_json::Value> {
        let p: Params = parse_params(raw)?;
        check(&p)?;
        serde_json::to_value(&p).map_err(|e| StageError::internal(e.to_string()))
    }
    fn prepare(&self, ctx: &PrepareContext) -> StageResult<Box<dyn PreparedStage>> {
        let p: Params = params_from(ctx.params)?;
        let mut work = vec![Work::CurveAndMoves];
        work.extend(p.response_q2_deg.iter().map(|&q2| Work::Response { q2_deg: q2 }));
        let items = work
            .iter()
            .map(|w| {
                let id = w.id();
                Item {
                    fingerprint: Fingerprint::new().bytes(id.as_bytes()).finish(),
                    id,
                }
            })
            .collect();
        Ok(Box::new(Prepared { items, work, params: p }))
    }
}

enum Work {
    CurveAndMoves,
    Response { q2_deg: f64 },
}

impl Work {
    fn id(&self) -> String {
        match self {
            Work::CurveAndMoves => "curve_and_moves".into(),
            Work::Response { q2_deg } => format!("response_q2_{q2_deg}"),
        }
    }
}

struct Prepared {
    items: Vec<Item>,
    work: Vec<Work>,
    params: UnderactuatedParams,
}

impl PreparedStage for Prepared {
    fn items(&self) -> &[Item] {
        &self.items
    }

    fn run_item(&self, index: usize) -> StageResult<ItemOutput> {
        let p = &self.params;
        let mut files = Vec::new();
        let mut errors = Vec::new();
        let mut plot = |name: String, svg: Result<String, plots::PlotError>| match svg {
            Ok(s) => files.push((name, s.into_bytes())),
            Err(e) => errors.push(StageError::new(ErrorKind::Compute, e.to_string())),
        };
        let (curve, moves, responses, peaks) = match &self.work[index] {
            Work::CurveAndMoves => {
                let out = run(&UnderactuatedParams {
                    response_q2_deg: Vec::new(),
                    ..p.clone()
                })
                .map_err(|e| e.to_string())?;
                plot(
                    "natural_frequencies.svg".into(),
                    plots::natural_frequencies_svg(&out.natural_frequencies),
                );
                for &t_f in &p.ptp.t_f_s {
                    plot(
                        format!("trajectory_tf_{t_f}s.svg"),
                        plots::trajectory_svg(&out.trajectories, t_f),
                    );
                }
                plot(
                    "end_effector_paths.svg".into(),
                    plots::end_effector_paths_svg(&out.trajectories),
                );
                (out.natural_frequencies, out.trajectories, Vec::new(), Vec::new())
            }
            Work::Response { q2_deg } => {
                let q2 = q2_deg.to_radians();
                let err = |e: spindle_mechanics::planar::ArmError| e.to_string();
                let ua = p.arm.underactuated().map_err(err)?;
                let fa = p.arm.fully_actuated().map_err(err)?;
                let r_ua = sweep(ArmSystem::Underactuated, &ua, &[0.0, q2, 0.0], &p.sweep).map_err(err)?;
                let r_fa = sweep(ArmSystem::FullyActuated, &fa, &[0.0, q2], &p.sweep).map_err(err)?;
                let (n_ua, n_fa) = (
                    natural_frequencies_hz(&ua, q2).map_err(err)?,
                    natural_frequencies_hz(&fa, q2).map_err(err)?,
                );
                let peaks = active_peak_reduction(&r_ua, &r_fa, &n_ua, &n_fa);
                let mut responses = r_ua;
                responses.extend(r_fa);
                for (system, natural) in [(ArmSystem::Underactuated, &n_ua), (ArmSystem::FullyActuated, &n_fa)] {
                    plot(
                        format!("response_{}_q2_{q2_deg}deg.svg", system.as_str()),
                        plots::response_svg(&responses, system, q2, natural),
                    );
                }
                (Vec::new(), Vec::new(), responses, peaks)
            }
        };
        let tables = vec![
            curve_batch(&curve)?,
            moves_batch(&moves)?,
            response_batch(&responses)?,
            peaks_batch(&peaks)?,
        ];
        Ok(ItemOutput { tables, errors, files })
    }
}

fn floats<T>(rows: &[T], f: impl Fn(&T) -> f64) -> ArrayRef {
    Arc::new(Float64Array::from(rows.iter().map(f).collect::<Vec<_>>()))
}

fn systems<T>(rows: &[T], f: impl Fn(&T) -> ArmSystem) -> ArrayRef {
    Arc::new(StringArray::from(
        rows.iter().map(|r| f(r).as_str()).collect::<Vec<_>>(),
    ))
}

fn curve_batch(rows: &[NaturalFrequencyRow]) -> Result<RecordBatch, String> {
    batch(
        "natural_frequencies",
        vec![
            systems(rows, |r| r.system),
            floats(rows, |r| r.q2_rad),
            Arc::new(Int64Array::from(rows.iter().map(|r| r.mode as i64).collect::<Vec<_>>())),
            floats(rows, |r| r.freq_hz),
        ],
    )
}

fn moves_batch(rows: &[TrajectorySample]) -> Result<RecordBatch, String> {
    batch(
        "ptp_trajectories",
        vec![
            systems(rows, |r| r.system),
            floats(rows, |r| r.t_f_s),
            floats(rows, |r| r.time_s),
            floats(rows, |r| r.q1_rad),
            floats(rows, |r| r.q2_rad),
            Arc::new(Float64Array::from(rows.iter().map(|r| r.q3_rad).collect::<Vec<_>>())),
            floats(rows, |r| r.tau1_n_m),
            floats(rows, |r| r.tau2_n_m),
            floats(rows, |r| r.ee_x_m),
            floats(rows, |r| r.ee_y_m),
        ],
    )
}

fn response_batch(rows: &[ResponseRow]) -> Result<RecordBatch, String> {
    batch(
        "forced_response",
        vec![
            systems(rows, |r| r.system),
            floats(rows, |r| r.q2_rad),
            floats(rows, |r| r.freq_hz),
            floats(rows, |r| r.amp_q1_rad),
            floats(rows, |r| r.amp_q2_rad),
            Arc::new(Float64Array::from(
                rows.iter().map(|r| r.amp_q3_rad).collect::<Vec<_>>(),
            )),
            floats(rows, |r| r.ee_amplitude_m),
        ],
    )
}

fn peaks_batch(rows: &[PeakReductionRow]) -> Result<RecordBatch, String> {
    batch(
        "peak_reduction",
        vec![
            floats(rows, |r| r.q2_rad),
            Arc::new(Int64Array::from(
                rows.iter().map(|r| r.active_mode as i64).collect::<Vec<_>>(),
            )),
            Arc::new(Int64Array::from(
                rows.iter().map(|r| r.joint as i64).collect::<Vec<_>>(),
            )),
            floats(rows, |r| r.peak_underactuated),
            floats(rows, |r| r.freq_underactuated_hz),
            floats(rows, |r| r.peak_fully_actuated),
            floats(rows, |r| r.freq_fully_actuated_hz),
            floats(rows, |r| r.reduction),
        ],
    )
}
