//! SVG plots of the identification with plotters' SVG backend (no system
//! fonts: the backend writes text elements and sizes them with plotters'
//! built-in estimate): the stabilization diagram (poles per model order,
//! marked new / frequency-stable / stable, the pole clusters ringed green
//! when kept and orange when dropped, chosen modes as vertical lines,
//! summed FRF magnitude behind it) and measured vs synthesized FRF
//! magnitude. Functions return the SVG as a `String`; [`png_from_svg`]
//! rasterises one with resvg and the embedded DejaVu Sans, so PNGs look
//! the same on every machine. Writing is the caller's.

use plotters::prelude::*;

use std::sync::{Arc, OnceLock};

use crate::clusters::{ClusterVerdict, PoleCluster};
use crate::error::{ModalError, Result};
use crate::frf::FrfData;
use crate::lscf::{PoleStatus, SelectedPole, StabilizationDiagram};

/// DejaVu Sans (Bitstream Vera licence, `assets/DejaVuSans-LICENSE.txt`), the only font of the PNGs.
static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

fn font_db() -> Arc<resvg::usvg::fontdb::Database> {
    static DB: OnceLock<Arc<resvg::usvg::fontdb::Database>> = OnceLock::new();
    DB.get_or_init(|| {
        let mut db = resvg::usvg::fontdb::Database::new();
        db.load_font_data(FONT.to_vec());
        db.set_sans_serif_family("DejaVu Sans");
        db.set_serif_family("DejaVu Sans");
        db.set_monospace_family("DejaVu Sans");
        Arc::new(db)
    })
    .clone()
}

/// Rasterises an SVG of this module to PNG bytes (same pixel size).
pub fn png_from_svg(plot: &str, svg: &str) -> Result<Vec<u8>> {
    let err = plot_err(plot);
    let options = resvg::usvg::Options {
        font_family: "DejaVu Sans".into(),
        fontdb: font_db(),
        ..Default::default()
    };
    let tree = resvg::usvg::Tree::from_str(svg, &options).map_err(|e| err(e.to_string()))?;
    let size = tree.size().to_int_size();
    let mut pixmap = resvg::tiny_skia::Pixmap::new(size.width(), size.height())
        .ok_or_else(|| err(format!("{}x{} is not a drawable size", size.width(), size.height())))?;
    resvg::render(&tree, resvg::tiny_skia::Transform::default(), &mut pixmap.as_mut());
    pixmap.encode_png().map_err(|e| err(e.to_string()))
}

fn plot_err(plot: &str) -> impl Fn(String) -> ModalError + '_ {
    move |reason| ModalError::Plot {
        plot: plot.to_string(),
        reason,
    }
}

/// Stabilization diagram as SVG with the pole clusters ringed; `frfs` adds the normalised summed |H| (log scale) behind the poles.
pub fn stabilization_svg(
    diagram: &StabilizationDiagram,
    modes: &[SelectedPole],
    clusters: &[PoleCluster],
    frfs: Option<&FrfData>,
) -> Result<String> {
    let err = plot_err("stabilization");
    let (lo, hi) = diagram.band_hz;
    let max_order = diagram.orders.iter().copied().max().unwrap_or(1) as f64;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (900, 560)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
        let mut chart = ChartBuilder::on(&root)
            .caption("Stabilization diagram (pLSCF)", ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(lo..hi, 0.0..max_order + 2.0)
            .map_err(|e| err(e.to_string()))?;
        chart
            .configure_mesh()
            .x_desc("frequency [Hz]")
            .y_desc("model order")
            .draw()
            .map_err(|e| err(e.to_string()))?;
        if let Some(frfs) = frfs {
            let inside: Vec<(f64, f64)> = frfs
                .freq_hz
                .iter()
                .enumerate()
                .filter(|(_, &f)| f >= lo && f <= hi)
                .map(|(k, &f)| (f, frfs.channels.iter().map(|c| c.h[k].norm()).sum::<f64>()))
                .collect();
            let (mn, mx) = inside.iter().fold((f64::INFINITY, 0.0f64), |(a, b), &(_, v)| {
                (if v > 0.0 { a.min(v) } else { a }, b.max(v))
            });
            if mx > 0.0 && mn.is_finite() && mx > mn {
                let span = (mx / mn).log10();
                let curve = inside
                    .iter()
                    .map(|&(f, v)| (f, (v.max(mn) / mn).log10() / span * max_order));
                chart
                    .draw_series(LineSeries::new(curve, RGBColor(160, 160, 160).stroke_width(1)))
                    .map_err(|e| err(e.to_string()))?;
            }
        }
        for m in modes {
            chart
                .draw_series(LineSeries::new(
                    [(m.freq_hz, 0.0), (m.freq_hz, max_order + 2.0)],
                    GREEN.stroke_width(1),
                ))
                .map_err(|e| err(e.to_string()))?;
        }
        let marks = |status: PoleStatus| {
            diagram
                .poles
                .iter()
                .filter(move |p| p.status == status)
                .map(|p| (p.freq_hz, p.order as f64))
        };
        chart
            .draw_series(marks(PoleStatus::New).map(|c| Cross::new(c, 2, RGBColor(150, 150, 150).stroke_width(1))))
            .map_err(|e| err(e.to_string()))?
            .label("new")
            .legend(|(x, y)| Cross::new((x, y), 3, RGBColor(150, 150, 150)));
        chart
            .draw_series(marks(PoleStatus::Frequency).map(|c| Circle::new(c, 2, BLUE.stroke_width(1))))
            .map_err(|e| err(e.to_string()))?
            .label("stable frequency")
            .legend(|(x, y)| Circle::new((x, y), 3, BLUE));
        chart
            .draw_series(marks(PoleStatus::Stable).map(|c| Circle::new(c, 2, RED.filled())))
            .map_err(|e| err(e.to_string()))?
            .label("stable frequency and damping")
            .legend(|(x, y)| Circle::new((x, y), 3, RED.filled()));
        let ring = |kept: bool| {
            clusters
                .iter()
                .filter(move |c| (c.verdict == ClusterVerdict::Kept) == kept && c.n_poles >= 3)
                .flat_map(|c| c.points.iter().map(|&(o, f)| (f, o as f64)))
                .filter(|&(f, _)| f >= lo && f <= hi)
        };
        let orange = RGBColor(230, 140, 0);
        chart
            .draw_series(ring(false).map(|c| Circle::new(c, 4, orange.stroke_width(1))))
            .map_err(|e| err(e.to_string()))?
            .label("cluster dropped (pole_clusters.reason)")
            .legend(move |(x, y)| Circle::new((x, y), 4, orange.stroke_width(1)));
        chart
            .draw_series(ring(true).map(|c| Circle::new(c, 4, GREEN.stroke_width(2))))
            .map_err(|e| err(e.to_string()))?
            .label("cluster kept as a mode")
            .legend(|(x, y)| Circle::new((x, y), 4, GREEN.stroke_width(2)));
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| err(e.to_string()))?;
        root.present().map_err(|e| err(e.to_string()))?;
    }
    Ok(svg)
}

/// Measured vs synthesized |H| in dB for channel `channel` of `measured` on the synthesized lines.
pub fn frf_comparison_svg(measured: &FrfData, synthesized: &FrfData, channel: usize) -> Result<String> {
    let err = plot_err("frf_comparison");
    let (Some(m), Some(s)) = (measured.channels.get(channel), synthesized.channels.get(channel)) else {
        return Err(ModalError::InvalidParameter {
            name: "channel".into(),
            reason: format!("{channel} is not a channel index"),
        });
    };
    let db = |v: f64| 20.0 * v.max(1e-300).log10();
    let meas: Vec<(f64, f64)> = synthesized
        .freq_hz
        .iter()
        .filter_map(|&f| {
            measured
                .freq_hz
                .iter()
                .position(|&g| g == f)
                .map(|k| (f, db(m.h[k].norm())))
        })
        .collect();
    let syn: Vec<(f64, f64)> = synthesized
        .freq_hz
        .iter()
        .zip(&s.h)
        .map(|(&f, h)| (f, db(h.norm())))
        .collect();
    if syn.is_empty() {
        return Err(ModalError::InvalidParameter {
            name: "synthesized".into(),
            reason: "no lines".into(),
        });
    }
    let (lo, hi) = (syn[0].0, syn[syn.len() - 1].0);
    let (ymin, ymax) = meas
        .iter()
        .chain(&syn)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &(_, v)| {
            (a.min(v), b.max(v))
        });
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (900, 480)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                format!("{} / {}: measured vs synthesized", m.response, m.reference),
                ("sans-serif", 20),
            )
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(lo..hi.max(lo + 1e-9), (ymin - 3.0)..(ymax + 3.0))
            .map_err(|e| err(e.to_string()))?;
        chart
            .configure_mesh()
            .x_desc("frequency [Hz]")
            .y_desc("|H| [dB]")
            .draw()
            .map_err(|e| err(e.to_string()))?;
        chart
            .draw_series(LineSeries::new(meas, BLUE.stroke_width(1)))
            .map_err(|e| err(e.to_string()))?
            .label("measured")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 16, y)], BLUE));
        chart
            .draw_series(LineSeries::new(syn, RED.stroke_width(2)))
            .map_err(|e| err(e.to_string()))?
            .label("synthesized")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 16, y)], RED));
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| err(e.to_string()))?;
        root.present().map_err(|e| err(e.to_string()))?;
    }
    Ok(svg)
}
