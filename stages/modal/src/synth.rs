//! Synthetic hammer tests from a known modal model, by modal superposition in
//! the time domain: each mode r obeys q'' + 2 zeta w q' + w^2 q = f(t), solved
//! exactly between samples for a half-sine hammer pulse through the complex
//! state z' = f + lambda z (q = Im z / w_d, q'' = f + Im(lambda^2 z) / w_d).
//! Blows, Gaussian sensor noise at a chosen SNR (channel RMS over noise RMS),
//! double hits and clipping are options. Default: the Adept Viper s650 of
//! thesis Table 13 (fs 1024 Hz, 2048 samples, 3 blows, 11 points x 3 axes).
//! Pure and seeded (ChaCha8): same seed, same bytes.

use std::f64::consts::PI;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::frf::C64;
use crate::recording::{Axis, Channel, ChannelId, PointId, Recording, ResponseChannel, SignalUnit};
use crate::sidecar::{ChannelSpec, ForceSensor, PointSpec, Sidecar};

/// Natural frequencies of the Viper s650 (thesis Table 13, joints 1, 2, 3, 5, 4 in frequency order), Hz.
pub const VIPER_FREQ_HZ: [f64; 5] = [13.0, 17.5, 33.5, 88.0, 92.5];
/// Damping ratios matching `VIPER_FREQ_HZ` (Table 13), fraction.
pub const VIPER_ZETA: [f64; 5] = [0.023, 0.019, 0.027, 0.094, 0.027];

/// One mode of a synthetic structure.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModeSpec {
    /// Undamped natural frequency, Hz.
    pub freq_hz: f64,
    /// Viscous damping ratio, fraction.
    pub zeta: f64,
    /// Mode shape at each response channel (mass-normalised: unit modal mass).
    pub shape: Vec<f64>,
    /// Mode shape at the hammer point along the blow direction.
    pub input_shape: f64,
}

/// A modal model: modes and the channels they are observed at.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModalModel {
    /// Response channels, in the order of each `ModeSpec::shape`.
    pub responses: Vec<ChannelId>,
    /// Hammer point and direction.
    pub reference: ChannelId,
    /// The modes.
    pub modes: Vec<ModeSpec>,
}

impl ModalModel {
    /// Exact accelerance of the model at `freq_hz` for response `channel`.
    pub fn accelerance(&self, channel: usize, freq_hz: f64) -> C64 {
        let iw = C64::new(0.0, 2.0 * PI * freq_hz);
        self.modes
            .iter()
            .map(|m| {
                let w = 2.0 * PI * m.freq_hz;
                iw * iw * (m.shape[channel] * m.input_shape) / (w * w + iw * iw + 2.0 * m.zeta * w * iw)
            })
            .sum()
    }
}

/// A second impact following the first.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DoubleHit {
    /// 1-based blows that get a double hit.
    pub blows: Vec<usize>,
    /// Delay of the second pulse after the first, seconds.
    pub delay_s: f64,
    /// Peak of the second pulse relative to the first.
    pub ratio: f64,
}

/// Clipping of the response channels (ADC overload).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Clipping {
    /// 1-based blows whose responses are clipped.
    pub blows: Vec<usize>,
    /// Clip level as a fraction of each channel's peak in that blow.
    pub level_fraction: f64,
}

/// Everything that defines a synthetic hammer test.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HammerTestSpec {
    /// Name of the produced recording.
    pub name: String,
    /// The structure.
    pub model: ModalModel,
    /// Sample rate, Hz.
    pub sample_rate_hz: f64,
    /// Samples per blow.
    pub block_len: usize,
    /// Number of blows.
    pub n_blows: usize,
    /// Pulse start after the block start, seconds.
    pub pretrigger_s: f64,
    /// Half-sine pulse duration, seconds.
    pub pulse_duration_s: f64,
    /// Nominal pulse peak, N (each blow varies by up to +-10 %).
    pub pulse_peak_n: f64,
    /// Signal-to-noise ratio of every channel (RMS over noise RMS), dB; `None`: noise-free.
    pub snr_db: Option<f64>,
    /// Optional double hits.
    pub double_hit: Option<DoubleHit>,
    /// Optional clipping.
    pub clipping: Option<Clipping>,
    /// Samples of silence between blocks in a continuous record; `None`: segmented blows.
    pub continuous_gap: Option<usize>,
}

/// Point ids of the Viper test: `p1` (base) to `p11` (tool).
pub fn viper_points() -> Vec<PointId> {
    (1..=11).map(|i| PointId(format!("p{i}"))).collect()
}

/// Nominal point positions along the Viper s650 in configuration T1 (base to tool), metres, to the millimetre.
pub fn viper_positions_m() -> Vec<[f64; 3]> {
    (0..11)
        .map(|i| {
            let s = i as f64 / 10.0;
            let p = [
                0.075 + 0.3 * s,
                0.02 * (i % 3) as f64,
                0.335 + 0.27 * s.min(0.5) * 2.0 - 0.2 * (s - 0.5).max(0.0),
            ];
            p.map(|v| (v * 1000.0).round() / 1000.0)
        })
        .collect()
}

/// The Viper s650 modal model of Table 13 with mode shapes drawn from `seed`
/// (normal entries, unit modal mass), hammer at the tool point along z.
pub fn viper_s650_model(seed: u64) -> ModalModel {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let responses: Vec<ChannelId> = viper_points()
        .into_iter()
        .flat_map(|p| {
            [Axis::X, Axis::Y, Axis::Z].map(|a| ChannelId {
                point: p.clone(),
                axis: a,
            })
        })
        .collect();
    let modes = VIPER_FREQ_HZ
        .iter()
        .zip(VIPER_ZETA)
        .enumerate()
        .map(|(r, (&f, z))| ModeSpec {
            freq_hz: f,
            zeta: z,
            shape: (0..responses.len()).map(|_| 0.3 * gaussian(&mut rng)).collect(),
            input_shape: if r % 2 == 0 { 0.4 } else { -0.4 },
        })
        .collect();
    ModalModel {
        responses,
        reference: ChannelId::new("p11", Axis::Z),
        modes,
    }
}

impl HammerTestSpec {
    /// The thesis' test of the Viper (Table 13 modes, 1024 Hz, 2048 samples, 3 blows, 33 channels).
    pub fn viper_default(seed: u64) -> HammerTestSpec {
        HammerTestSpec {
            name: "viper_t1".into(),
            model: viper_s650_model(seed),
            sample_rate_hz: 1024.0,
            block_len: 2048,
            n_blows: 3,
            pretrigger_s: 0.02,
            pulse_duration_s: 0.003,
            pulse_peak_n: 200.0,
            snr_db: Some(40.0),
            double_hit: None,
            clipping: None,
            continuous_gap: None,
        }
    }
}

/// A sidecar describing the Viper test: sensitivities of the thesis' sensors and point positions.
pub fn viper_sidecar() -> Sidecar {
    Sidecar {
        sample_rate_hz: Some(1024.0),
        force: ForceSensor {
            point: Some(PointId("p11".into())),
            direction: Some([0.0, 0.0, -1.0]),
            sensitivity_mv_per_n: Some(0.2549),
        },
        accelerometer_sensitivity_mv_per_ms2: Some(50.5),
        points: viper_points()
            .into_iter()
            .zip(viper_positions_m())
            .map(|(id, position_m)| PointSpec { id, position_m })
            .collect(),
        channels: vec![ChannelSpec {
            point: PointId("p11".into()),
            axis: Axis::Z,
            direction: Some([0.0, 0.0, 1.0]),
            sensitivity_mv_per_ms2: None,
        }],
    }
}

fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = 1.0 - rng.random::<f64>();
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (2.0 * PI * u2).cos()
}

#[derive(Clone, Copy)]
struct Pulse {
    start_s: f64,
    duration_s: f64,
    peak_n: f64,
}

impl Pulse {
    fn force(&self, t: f64) -> f64 {
        let u = t - self.start_s;
        if (0.0..=self.duration_s).contains(&u) {
            self.peak_n * (PI * u / self.duration_s).sin()
        } else {
            0.0
        }
    }

    /// Integral of f(tau) exp(lambda (t1 - tau)) over [t0, t1] inside the pulse.
    fn response_increment(&self, lambda: C64, t0: f64, t1: f64) -> C64 {
        let u0 = t0.max(self.start_s);
        let u1 = t1.min(self.start_s + self.duration_s);
        if u1 <= u0 {
            return C64::new(0.0, 0.0);
        }
        let wp = PI / self.duration_s;
        let mut total = C64::new(0.0, 0.0);
        for sign in [1.0, -1.0] {
            let k = C64::new(0.0, sign * wp) - lambda;
            let at = |u: f64| (lambda * (t1 - u)).exp() * C64::new(0.0, sign * wp * (u - self.start_s)).exp() / k;
            total += (at(u1) - at(u0)) * sign;
        }
        total * self.peak_n / C64::new(0.0, 2.0)
    }
}

/// Clean force and accelerations for pulses on a record of `n` samples starting at rest.
fn simulate(model: &ModalModel, pulses: &[Pulse], fs: f64, n: usize) -> (Vec<f64>, Vec<Vec<f64>>) {
    let dt = 1.0 / fs;
    let force: Vec<f64> = (0..n)
        .map(|k| pulses.iter().map(|p| p.force(k as f64 * dt)).sum())
        .collect();
    let mut acc = vec![vec![0.0; n]; model.responses.len()];
    for m in &model.modes {
        let w = 2.0 * PI * m.freq_hz;
        let wd = w * (1.0 - m.zeta * m.zeta).sqrt();
        let lambda = C64::new(-m.zeta * w, wd);
        let step = (lambda * dt).exp();
        let mut z = C64::new(0.0, 0.0);
        let mut modal_acc = vec![0.0; n];
        for k in 0..n {
            if k > 0 {
                let t0 = (k - 1) as f64 * dt;
                let t1 = k as f64 * dt;
                z = z * step + pulses.iter().map(|p| p.response_increment(lambda, t0, t1)).sum::<C64>();
            }
            modal_acc[k] = force[k] + (lambda * lambda * z).im / wd;
        }
        for (ch, a) in acc.iter_mut().enumerate() {
            let gain = m.shape[ch] * m.input_shape;
            a.iter_mut().zip(&modal_acc).for_each(|(v, q)| *v += gain * q);
        }
    }
    (force, acc)
}

fn add_noise(x: &mut [f64], snr_db: f64, rng: &mut ChaCha8Rng) {
    let rms = (x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64).sqrt();
    let sd = rms / 10f64.powf(snr_db / 20.0);
    x.iter_mut().for_each(|v| *v += sd * gaussian(rng));
}

/// Generates the recording of `spec` (SI units), reproducible from `seed`.
pub fn synthesize(spec: &HammerTestSpec, seed: u64) -> Recording {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x6d6f_6461_6c00);
    let fs = spec.sample_rate_hz;
    let n = spec.block_len;
    let n_ch = spec.model.responses.len();
    let mut force = Vec::new();
    let mut acc = vec![Vec::new(); n_ch];
    let mut ranges = Vec::new();
    let mut blow_pulses = Vec::new();
    for b in 1..=spec.n_blows {
        let peak = spec.pulse_peak_n * (0.9 + 0.2 * rng.random::<f64>());
        let start = spec.pretrigger_s + rng.random::<f64>() / fs;
        let mut pulses = vec![Pulse {
            start_s: start,
            duration_s: spec.pulse_duration_s,
            peak_n: peak,
        }];
        if let Some(d) = spec.double_hit.as_ref().filter(|d| d.blows.contains(&b)) {
            pulses.push(Pulse {
                start_s: start + d.delay_s,
                duration_s: spec.pulse_duration_s,
                peak_n: peak * d.ratio,
            });
        }
        blow_pulses.push(pulses);
    }
    match spec.continuous_gap {
        None => {
            for pulses in &blow_pulses {
                let (f, a) = simulate(&spec.model, pulses, fs, n);
                ranges.push(force.len()..force.len() + n);
                force.extend(f);
                acc.iter_mut().zip(a).for_each(|(dst, src)| dst.extend(src));
            }
        }
        Some(gap) => {
            let period = n + gap;
            let shifted: Vec<Pulse> = blow_pulses
                .iter()
                .enumerate()
                .flat_map(|(b, ps)| {
                    ps.iter().map(move |p| Pulse {
                        start_s: p.start_s + (b * period) as f64 / fs,
                        ..*p
                    })
                })
                .collect();
            let (f, a) = simulate(&spec.model, &shifted, fs, period * spec.n_blows);
            force = f;
            acc = a;
            ranges = (0..spec.n_blows).map(|b| b * period..b * period + n).collect();
        }
    }
    if let Some(snr) = spec.snr_db {
        for r in &ranges {
            add_noise(&mut force[r.clone()], snr, &mut rng);
            for a in &mut acc {
                add_noise(&mut a[r.clone()], snr, &mut rng);
            }
        }
    }
    if let Some(c) = &spec.clipping {
        for &b in &c.blows {
            let Some(r) = ranges.get(b.wrapping_sub(1)) else {
                continue;
            };
            for a in &mut acc {
                let seg = &mut a[r.clone()];
                let level = c.level_fraction * seg.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                seg.iter_mut().for_each(|v| *v = v.clamp(-level, level));
            }
        }
    }
    Recording {
        name: spec.name.clone(),
        sample_rate_hz: fs,
        force: Channel {
            name: "force_n".into(),
            unit: SignalUnit::Newton,
            sensitivity_mv_per_unit: None,
            samples: force,
        },
        reference: spec.model.reference.clone(),
        responses: spec
            .model
            .responses
            .iter()
            .zip(acc)
            .map(|(id, samples)| ResponseChannel {
                id: id.clone(),
                channel: Channel {
                    name: id.to_string(),
                    unit: SignalUnit::MetrePerSecond2,
                    sensitivity_mv_per_unit: None,
                    samples,
                },
            })
            .collect(),
        blows: spec.continuous_gap.is_none().then_some(ranges),
        timing: None,
    }
}

/// Frequencies (Hz) and damping ratios of [`hard_model`] before its seeded
/// jitter: a mode, a weak mode about 25 % below its neighbour in peak
/// response, three modes within 7 % (1-2 % damping), a last mode.
pub const HARD_FREQ_HZ: [f64; 6] = [19.0, 27.0, 44.0, 45.5, 47.0, 71.0];
/// Damping ratios of [`HARD_FREQ_HZ`].
pub const HARD_ZETA: [f64; 6] = [0.02, 0.015, 0.012, 0.018, 0.015, 0.025];

/// A structure with the cases that defeat simple pole picking, drawn from
/// `seed`: the Viper's 33 channels, frequencies of [`HARD_FREQ_HZ`] moved by
/// up to +-1 % (the triple keeps its spacing within 7 %), mode 2 visible in
/// only 4 channels (elsewhere 5 % of a normal shape) and 25 % weaker at the
/// hammer, random shapes elsewhere.
pub fn hard_model(seed: u64) -> ModalModel {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x6861_7264);
    let base = viper_s650_model(seed);
    let n = base.responses.len();
    let shift = 1.0 + 0.01 * (2.0 * rng.random::<f64>() - 1.0);
    let strong: Vec<usize> = (0..4).map(|_| rng.random_range(0..n)).collect();
    let modes = HARD_FREQ_HZ
        .iter()
        .zip(HARD_ZETA)
        .enumerate()
        .map(|(r, (&f, z))| {
            let jitter = if (2..5).contains(&r) {
                shift
            } else {
                1.0 + 0.01 * (2.0 * rng.random::<f64>() - 1.0)
            };
            let shape: Vec<f64> = (0..n)
                .map(|c| {
                    let g = 0.3 * gaussian(&mut rng);
                    if r == 1 && !strong.contains(&c) {
                        0.05 * g
                    } else {
                        g
                    }
                })
                .collect();
            ModeSpec {
                freq_hz: f * jitter,
                zeta: z,
                shape,
                input_shape: match r {
                    1 => 0.3,
                    r if r % 2 == 0 => 0.4,
                    _ => -0.4,
                },
            }
        })
        .collect();
    ModalModel {
        responses: base.responses,
        reference: base.reference,
        modes,
    }
}

impl HammerTestSpec {
    /// The Viper's acquisition (1024 Hz, 2048 samples: 0.5 Hz lines, 3 blows) on [`hard_model`].
    pub fn hard(seed: u64, snr_db: f64) -> HammerTestSpec {
        HammerTestSpec {
            name: "hard".into(),
            model: hard_model(seed),
            snr_db: Some(snr_db),
            ..HammerTestSpec::viper_default(seed)
        }
    }
}
