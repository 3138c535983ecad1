//! `modal_fit`: modal identification of each recording's FRFs (thesis
//! 5.2.2): pLSCF over the model orders with a stabilization diagram, the
//! physical poles chosen automatically, ML refinement and LSFD residues.
//! One item per recording of the `frf` table; side files per recording:
//! the stabilization diagram and measured vs synthesized FRF (SVG), and on
//! request UFF 58 FRFs and UFF 55 mode shapes for other modal software.

use super::params::validate;
use crate::data::{f64_col, group_rows, input, str_col, take_rows, Fingerprint};
use crate::kinds::batch;
use crate::registry::{
    check_params_as, params_from, schema_of, DataKind, InputSpec, Item, ItemOutput, PrepareContext, PreparedStage,
    StageKind,
};
use arrow::array::{Array, ArrayRef, BooleanArray, Float64Array, Int64Array, RecordBatch, StringArray};
use spindle_modal::frf::FrfChannel;
use spindle_modal::identify::ModalFit;
use spindle_modal::{identify, Axis, ChannelId, FrfData, FrfKind, ModalFitParams, C64};
use std::collections::BTreeMap;
use std::sync::Arc;

/// The `modal_fit` kind.
pub struct ModalFitKind;

static INPUTS: &[InputSpec] = &[
    InputSpec {
        name: "frf",
        data: DataKind::Table("frf"),
        optional: false,
        doc: "FRFs of one or more recordings (the `frf` table of a `frf` stage)",
        shard: crate::registry::Sharding::Whole,
    },
    InputSpec {
        name: "sensors",
        data: DataKind::Table("sensors"),
        optional: true,
        doc: "point positions and sensing directions (the `sensors` table of a `frf` stage) to place the mode shapes",
        shard: crate::registry::Sharding::Whole,
    },
];

impl StageKind for ModalFitKind {
    fn name(&self) -> &'static str {
        "modal_fit"
    }
    fn summary(&self) -> &'static str {
        "modes (frequency, damping, shapes) by pLSCF + automatic stabilization + LSFD, with plots (thesis 5.2.2)"
    }
    fn inputs(&self) -> &'static [InputSpec] {
        INPUTS
    }
    fn outputs(&self) -> &'static [&'static str] {
        &["modes", "mode_shapes", "pole_clusters", "mac"]
    }
    fn params_schema(&self) -> serde_json::Value {
        schema_of::<ModalFitParams>()
    }
    fn check_params(&self, raw: &toml::Table) -> crate::error::StageResult<serde_json::Value> {
        let canonical = check_params_as::<ModalFitParams>(raw)?;
        let p: ModalFitParams = params_from(&canonical)?;
        validate(None, Some(&p), &[])?;
        Ok(canonical)
    }
    fn prepare(&self, ctx: &PrepareContext) -> crate::error::StageResult<Box<dyn PreparedStage>> {
        let p: ModalFitParams = params_from(ctx.params)?;
        let table = input(ctx.inputs, "frf")?.table("frf")?;
        let sensors = match ctx.inputs.get("sensors") {
            Some(s) => Some(&s.table("sensors")?.batch),
            None => None,
        };
        Ok(Box::new(prepare_batch(&table.origin, &table.batch, sensors, &p)?))
    }
    fn cheap_to_replicate(&self) -> bool {
        true
    }
}

/// The `modal_fit` stage over an `frf` batch, ready to run (also used by `spindle modal`).
pub struct FitPrepared {
    items: Vec<Item>,
    groups: Vec<RecordBatch>,
    /// Per item: channel name -> (point, position, direction).
    sensors: Vec<BTreeMap<String, Placement>>,
    params: ModalFitParams,
    uff: Option<bool>,
    origin: String,
}

/// Where a channel sits: point, position (if known) and sensing direction.
#[derive(Debug, Clone, PartialEq)]
struct Placement {
    point: String,
    position_m: Option<[f64; 3]>,
    direction: [f64; 3],
}

/// The placements of one recording's channels from its `sensors` rows.
fn placements(b: &RecordBatch) -> Result<BTreeMap<String, Placement>, String> {
    let (channel, point) = (str_col(b, "channel")?, str_col(b, "point")?);
    let cols = ["x_m", "y_m", "z_m", "dir_x", "dir_y", "dir_z"]
        .iter()
        .map(|c| f64_col(b, c))
        .collect::<Result<Vec<_>, _>>()?;
    Ok((0..b.num_rows())
        .map(|i| {
            let pos = (0..3)
                .all(|k| !cols[k].is_null(i))
                .then(|| [0, 1, 2].map(|k| cols[k].value(i)));
            (
                channel.value(i).to_string(),
                Placement {
                    point: point.value(i).to_string(),
                    position_m: pos,
                    direction: [3, 4, 5].map(|k| cols[k].value(i)),
                },
            )
        })
        .collect())
}

/// Groups an `frf` batch into one item per recording, with that recording's `sensors` rows when given.
pub fn prepare_batch(
    origin: &str,
    frf: &RecordBatch,
    sensors: Option<&RecordBatch>,
    p: &ModalFitParams,
) -> Result<FitPrepared, String> {
    let mut by_recording: BTreeMap<String, RecordBatch> = BTreeMap::new();
    if let Some(s) = sensors {
        for (recording, rows) in group_rows(s, "recording", "recording")? {
            by_recording.insert(recording, take_rows(s, &rows)?);
        }
    }
    let mut items = Vec::new();
    let mut groups = Vec::new();
    let mut places = Vec::new();
    for (recording, rows) in group_rows(frf, "recording", "recording")? {
        let rows = take_rows(frf, &rows)?;
        let mut fp = Fingerprint::new().batch(&rows)?;
        let place = match by_recording.get(&recording) {
            Some(s) => {
                fp = fp.batch(s)?;
                placements(s)?
            }
            None => BTreeMap::new(),
        };
        items.push(Item {
            id: recording,
            fingerprint: fp.finish(),
        });
        groups.push(rows);
        places.push(place);
    }
    Ok(FitPrepared {
        items,
        groups,
        sensors: places,
        params: p.clone(),
        uff: p.uff.then_some(p.uff_binary),
        origin: origin.to_string(),
    })
}

/// Parses a channel name `acc_<point>_<axis>` back into its id.
pub fn parse_channel(name: &str) -> Option<ChannelId> {
    let rest = name.strip_prefix("acc_")?;
    let (point, axis) = rest.rsplit_once('_')?;
    (!point.is_empty()).then_some(())?;
    Some(ChannelId::new(point, Axis::parse(axis)?))
}

fn kind_of(name: &str) -> Option<FrfKind> {
    match name {
        "accelerance" => Some(FrfKind::Accelerance),
        "mobility" => Some(FrfKind::Mobility),
        "receptance" => Some(FrfKind::Receptance),
        _ => None,
    }
}

/// Rebuilds one recording's FRF set from its `frf` rows (channels in row order).
pub fn frfs_from_rows(origin: &str, recording: &str, b: &RecordBatch) -> Result<FrfData, String> {
    let at = |what: String| format!("{origin}: recording '{recording}': {what}");
    let (channel, reference) = (str_col(b, "channel")?, str_col(b, "reference")?);
    let (freq, re, im, coh) = (
        f64_col(b, "freq_hz")?,
        f64_col(b, "real")?,
        f64_col(b, "imag")?,
        f64_col(b, "coherence")?,
    );
    let (kind_col, psd, decay) = (
        str_col(b, "frf_kind")?,
        f64_col(b, "force_psd_n2")?,
        f64_col(b, "window_decay_per_s")?,
    );
    let mut channels: Vec<(String, String, Vec<usize>)> = Vec::new();
    for i in 0..b.num_rows() {
        let key = (channel.value(i), reference.value(i));
        match channels.last_mut() {
            Some((c, r, rows)) if (c.as_str(), r.as_str()) == key => rows.push(i),
            _ => {
                if channels.iter().any(|(c, r, _)| (c.as_str(), r.as_str()) == key) {
                    return Err(at(format!("FRF {}/{} is not in consecutive rows", key.0, key.1)));
                }
                channels.push((key.0.to_string(), key.1.to_string(), vec![i]));
            }
        }
    }
    let Some((_, _, first)) = channels.first() else {
        return Err(at("no FRF rows".into()));
    };
    let freq_hz: Vec<f64> = first.iter().map(|&i| freq.value(i)).collect();
    let kind_name = kind_col.value(first[0]);
    let kind = kind_of(kind_name).ok_or_else(|| {
        at(format!(
            "frf_kind '{kind_name}' is not accelerance, mobility or receptance"
        ))
    })?;
    let force_autospectrum = (!psd.is_null(first[0])).then(|| first.iter().map(|&i| psd.value(i)).collect());
    let mut out = Vec::with_capacity(channels.len());
    for (c, r, rows) in &channels {
        if rows.len() != freq_hz.len() || rows.iter().zip(&freq_hz).any(|(&i, &f)| freq.value(i) != f) {
            return Err(at(format!(
                "FRF {c}/{r} is not on the frequency lines of {}",
                channels[0].0
            )));
        }
        if rows.iter().any(|&i| kind_col.value(i) != kind_name) {
            return Err(at(format!("FRF {c}/{r} mixes FRF kinds")));
        }
        let id =
            |name: &str| parse_channel(name).ok_or_else(|| at(format!("channel '{name}' is not acc_<point>_<axis>")));
        out.push(FrfChannel {
            response: id(c)?,
            reference: id(r)?,
            h: rows.iter().map(|&i| C64::new(re.value(i), im.value(i))).collect(),
            coherence: (coh.null_count() == 0).then(|| rows.iter().map(|&i| coh.value(i)).collect()),
        });
    }
    let data = FrfData {
        freq_hz,
        kind,
        channels: out,
        added_decay_per_s: decay.value(first[0]),
        force_autospectrum,
    };
    data.validate().map_err(|e| at(e.to_string()))?;
    Ok(data)
}

/// The channel drawn in the measured-vs-synthesized plot: the driving point
/// if measured, else the FRF with the most energy in the band.
fn plotted_channel(frfs: &FrfData) -> usize {
    frfs.channels
        .iter()
        .position(|c| c.response == c.reference)
        .unwrap_or_else(|| {
            let energy = |c: &FrfChannel| c.h.iter().map(|h| h.norm_sqr()).sum::<f64>();
            (0..frfs.channels.len())
                .max_by(|&a, &b| energy(&frfs.channels[a]).total_cmp(&energy(&frfs.channels[b])))
                .unwrap_or(0)
        })
}

/// What one recording's fit produced.
pub struct FitOutput {
    /// Recording name.
    pub recording: String,
    /// The FRFs fitted.
    pub frfs: FrfData,
    /// The identification.
    pub fit: ModalFit,
    /// Tables and side files as the stage writes them.
    pub output: ItemOutput,
}

impl FitPrepared {
    /// Fits item `index`, keeping the typed result.
    pub fn fit_item(&self, index: usize) -> Result<FitOutput, String> {
        let recording = &self.items[index].id;
        let frfs = frfs_from_rows(&self.origin, recording, &self.groups[index])?;
        let fit = identify(&frfs, &self.params).map_err(|e| format!("recording '{recording}': {e}"))?;
        let rows = fit.mode_rows(recording, &frfs);
        let n = rows.len();
        let modes = batch(
            "modes",
            vec![
                Arc::new(StringArray::from(vec![recording.as_str(); n])) as ArrayRef,
                Arc::new(Int64Array::from_iter_values(rows.iter().map(|r| r.mode as i64))),
                Arc::new(Float64Array::from_iter_values(rows.iter().map(|r| r.freq_hz))),
                Arc::new(Float64Array::from_iter_values(rows.iter().map(|r| r.zeta))),
                Arc::new(Float64Array::from_iter_values(rows.iter().map(|r| r.stability))),
                Arc::new(Int64Array::from_iter_values(
                    fit.modes.iter().map(|m| m.n_stable as i64),
                )),
                Arc::new(Float64Array::from_iter_values(rows.iter().map(|r| r.fit_error))),
            ],
        )?;
        let shapes = fit.lsfd.shape_rows();
        let n = shapes.len();
        let place: Vec<Placement> = shapes
            .iter()
            .map(|r| {
                self.sensors[index].get(&r.channel).cloned().unwrap_or_else(|| {
                    let id = parse_channel(&r.channel);
                    Placement {
                        point: id.as_ref().map_or_else(|| r.channel.clone(), |c| c.point.to_string()),
                        position_m: None,
                        direction: id.map_or([0.0; 3], |c| c.axis.unit_vector()),
                    }
                })
            })
            .collect();
        let pos = |k: usize| {
            Arc::new(Float64Array::from_iter(
                place.iter().map(|p| p.position_m.map(|v| v[k])),
            )) as ArrayRef
        };
        let dir = |k: usize| Arc::new(Float64Array::from_iter_values(place.iter().map(|p| p.direction[k]))) as ArrayRef;
        let mode_shapes = batch(
            "mode_shapes",
            vec![
                Arc::new(StringArray::from(vec![recording.as_str(); n])) as ArrayRef,
                Arc::new(Int64Array::from_iter_values(shapes.iter().map(|r| r.mode as i64))),
                Arc::new(StringArray::from_iter_values(shapes.iter().map(|r| r.channel.as_str()))),
                Arc::new(StringArray::from_iter_values(
                    shapes.iter().map(|r| r.reference.as_str()),
                )),
                Arc::new(Float64Array::from_iter_values(shapes.iter().map(|r| r.residue_re))),
                Arc::new(Float64Array::from_iter_values(shapes.iter().map(|r| r.residue_im))),
                Arc::new(Float64Array::from_iter_values(shapes.iter().map(|r| r.shape))),
                Arc::new(StringArray::from_iter_values(place.iter().map(|p| p.point.as_str()))),
                pos(0),
                pos(1),
                pos(2),
                dir(0),
                dir(1),
                dir(2),
            ],
        )?;
        let crows = fit.cluster_rows(&self.params.selection);
        let n = crows.len();
        let pole_clusters = batch(
            "pole_clusters",
            vec![
                Arc::new(StringArray::from(vec![recording.as_str(); n])) as ArrayRef,
                Arc::new(Int64Array::from_iter_values(crows.iter().map(|r| r.cluster as i64))),
                Arc::new(Float64Array::from_iter_values(crows.iter().map(|r| r.band_hz.0))),
                Arc::new(Float64Array::from_iter_values(crows.iter().map(|r| r.band_hz.1))),
                Arc::new(Float64Array::from_iter_values(crows.iter().map(|r| r.freq_hz))),
                Arc::new(Float64Array::from_iter_values(crows.iter().map(|r| r.zeta))),
                Arc::new(Int64Array::from_iter_values(crows.iter().map(|r| r.n_poles as i64))),
                Arc::new(Int64Array::from_iter_values(crows.iter().map(|r| r.first_order as i64))),
                Arc::new(Int64Array::from_iter_values(crows.iter().map(|r| r.last_order as i64))),
                Arc::new(Float64Array::from_iter_values(crows.iter().map(|r| r.stability))),
                Arc::new(Float64Array::from_iter_values(crows.iter().map(|r| r.mac_mean))),
                Arc::new(Float64Array::from_iter(crows.iter().map(|r| r.indicator))),
                Arc::new(BooleanArray::from(
                    crows.iter().map(|r| r.mode.is_some()).collect::<Vec<_>>(),
                )),
                Arc::new(Int64Array::from_iter(crows.iter().map(|r| r.mode.map(|m| m as i64)))),
                Arc::new(StringArray::from_iter_values(crows.iter().map(|r| r.reason.as_str()))),
            ],
        )?;
        let mrows = fit.mac_rows();
        let n = mrows.len();
        let mac = batch(
            "mac",
            vec![
                Arc::new(StringArray::from(vec![recording.as_str(); n])) as ArrayRef,
                Arc::new(Int64Array::from_iter_values(mrows.iter().map(|r| r.mode_a as i64))),
                Arc::new(Int64Array::from_iter_values(mrows.iter().map(|r| r.mode_b as i64))),
                Arc::new(Float64Array::from_iter_values(mrows.iter().map(|r| r.mac))),
            ],
        )?;
        let plot = |e: spindle_modal::ModalError| format!("recording '{recording}': {e}");
        let stabilization =
            spindle_modal::plot::stabilization_svg(&fit.diagram, &fit.modes, &fit.clusters, Some(&frfs))
                .map_err(plot)?;
        let frf_fit = spindle_modal::plot::frf_comparison_svg(&frfs, &fit.lsfd.synthesized, plotted_channel(&frfs))
            .map_err(plot)?;
        let mut files = Vec::new();
        for (name, svg) in [("stabilization", stabilization), ("frf_fit", frf_fit)] {
            let png = spindle_modal::plot::png_from_svg(name, &svg).map_err(plot)?;
            files.push((format!("{recording}/{name}.svg"), svg.into_bytes()));
            files.push((format!("{recording}/{name}.png"), png));
        }
        if let Some(binary) = self.uff {
            files.push((
                format!("{recording}/frf.uff"),
                spindle_modal::uff::write_frfs_uff58(&frfs, recording, binary),
            ));
            files.push((
                format!("{recording}/modes.uff"),
                spindle_modal::uff::write_uff55(&fit.lsfd, recording).into_bytes(),
            ));
        }
        Ok(FitOutput {
            recording: recording.clone(),
            frfs,
            fit,
            output: ItemOutput {
                tables: vec![modes, mode_shapes, pole_clusters, mac],
                errors: Vec::new(),
                files,
            },
        })
    }
}

impl PreparedStage for FitPrepared {
    fn items(&self) -> &[Item] {
        &self.items
    }

    fn run_item(&self, index: usize) -> crate::error::StageResult<ItemOutput> {
        Ok(self.fit_item(index)?.output)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn channel_names_parse_back_with_underscores_in_the_point() {
        assert_eq!(parse_channel("acc_p11_z"), Some(ChannelId::new("p11", Axis::Z)));
        assert_eq!(parse_channel("acc_arm_tip_x"), Some(ChannelId::new("arm_tip", Axis::X)));
        assert_eq!(parse_channel("acc__x"), None);
        assert_eq!(parse_channel("force_n"), None);
    }
}
