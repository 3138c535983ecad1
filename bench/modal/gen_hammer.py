"""Synthetic multi-channel hammer tests for the sdypy-EMA cross-check, made
independently of spindle's own generator (`spindle_modal::synth`).

spindle integrates each mode exactly between samples for a half-sine pulse;
here every mode is a continuous transfer function s^2 / (s^2 + 2 zeta w s +
w^2) discretised by scipy (first-order hold, matrix exponential) on a grid 16
times finer than the sample rate, filtered with scipy.signal.lfilter and then
sampled. Other structure, other channel layout, other pulse, other noise
generator (numpy PCG64), timestamps printed to 6 decimals like common exports.

Cases (issue 13), each drawn from a seed (frequencies moved by up to +-1.5 %
together, damping, shapes, pulses, noise):

- ``weak``: five modes; mode 2 visible in 3 of the 24 channels (5 % of a
  normal shape elsewhere) and its peak 25 % below that of its neighbour.
- ``triple``: five modes, three of them within 7 % (1-2 % damping, lines of
  0.5 Hz: the closest pair is 3-4 half-power bandwidths apart).

Writes ``<name>.csv`` (spindle's documented CSV: blow, time_s, force_n,
acc_<point>_<axis>) and ``<name>_truth.json`` (the true modes) into a folder.

    python3 bench/modal/gen_hammer.py OUT_DIR triple 30 7 [double]
"""
import json
import os
import sys

import numpy as np
from scipy import signal

FS = 1024.0
BLOCK = 2048  # 0.5 Hz lines
OVERSAMPLE = 16
POINTS = [f"n{k}" for k in range(1, 9)]
AXES = ["x", "y", "z"]
CHANNELS = [f"{p}_{a}" for p in POINTS for a in AXES]

STRUCTURES = {
    # (freq_hz, zeta range); the triple spans 7 %: 38.0 -> 40.66 Hz
    "weak": ([16.0, 21.5, 37.0, 58.0, 83.0], [(0.015, 0.025), (0.01, 0.02), (0.01, 0.02), (0.015, 0.03), (0.01, 0.02)]),
    "triple": ([17.0, 38.0, 39.3, 40.66, 66.0], [(0.015, 0.025), (0.01, 0.02), (0.01, 0.02), (0.01, 0.02), (0.015, 0.025)]),
}


def draw_model(kind, rng):
    """True modes: freq_hz, zeta, shape over CHANNELS, shape at the hammer."""
    freqs, zetas = STRUCTURES[kind]
    common = 1.0 + rng.uniform(-0.015, 0.015)
    modes = []
    for r, (f, (z_lo, z_hi)) in enumerate(zip(freqs, zetas)):
        shape = rng.normal(0.0, 1.0, len(CHANNELS))
        # a mode shape is never zero at the hammer, but its sign is free
        drive = rng.choice([-1.0, 1.0]) * rng.uniform(0.7, 1.0)
        modes.append({"freq_hz": f * common, "zeta": rng.uniform(z_lo, z_hi), "shape": shape, "drive": drive})
    if kind == "weak":
        w, n = modes[1], modes[0]
        strong = rng.choice(len(CHANNELS), 3, replace=False)
        mask = np.full(len(CHANNELS), 0.05)
        mask[strong] = 1.0
        w["shape"] = w["shape"] * mask
        # peak accelerance of mode r summed over channels ~ |drive| sum|shape| / (2 zeta)
        peak = lambda m: abs(m["drive"]) * np.abs(m["shape"]).sum() / (2 * m["zeta"])
        w["shape"] *= 0.75 * peak(n) / peak(w)
    return modes


def pulse(t, start, width, peak):
    """Half-sine hammer pulse."""
    x = np.zeros_like(t)
    on = (t >= start) & (t < start + width)
    x[on] = peak * np.sin(np.pi * (t[on] - start) / width)
    return x


def simulate(modes, n_blows, snr_db, double_blow, rng):
    """Force and accelerations per blow (segmented, each from rest)."""
    dt = 1.0 / (FS * OVERSAMPLE)
    t = np.arange(BLOCK * OVERSAMPLE) * dt
    filters = []
    for m in modes:
        w = 2 * np.pi * m["freq_hz"]
        num, den = [1.0, 0.0, 0.0], [1.0, 2 * m["zeta"] * w, w * w]
        b, a, _ = signal.cont2discrete((num, den), dt, method="foh")
        filters.append((np.ravel(b), a))
    blows = []
    for blow in range(1, n_blows + 1):
        start = 0.03 + rng.uniform(0.0, 1.0 / FS)
        width = 0.004 * rng.uniform(0.9, 1.1)
        force = pulse(t, start, width, 150.0 * rng.uniform(0.85, 1.15))
        if blow == double_blow:
            force += pulse(t, start + 0.0095, width, 0.4 * force.max())
        q = np.array([signal.lfilter(b, a, force) for b, a in filters])  # modal accelerations
        acc = np.array([m["drive"] * m["shape"] for m in modes]).T @ q
        f_s, a_s = force[::OVERSAMPLE], acc[:, ::OVERSAMPLE]
        if snr_db is not None:
            f_s = f_s + rng.normal(0.0, np.sqrt(np.mean(f_s**2)) / 10 ** (snr_db / 20), f_s.shape)
            sd = np.sqrt(np.mean(a_s**2, axis=1, keepdims=True)) / 10 ** (snr_db / 20)
            a_s = a_s + rng.normal(0.0, 1.0, a_s.shape) * sd
        blows.append((f_s, a_s))
    return blows


def write_case(out_dir, name, kind, snr_db, seed, double_hit):
    """Writes one test; returns (csv path, truth list)."""
    rng = np.random.default_rng(seed)
    modes = draw_model(kind, rng)
    n_blows = 4 if double_hit else 3
    blows = simulate(modes, n_blows, snr_db, 2 if double_hit else None, rng)
    path = os.path.join(out_dir, f"{name}.csv")
    with open(path, "w") as f:
        f.write("blow,time_s,force_n," + ",".join(f"acc_{c}" for c in CHANNELS) + "\n")
        for b, (force, acc) in enumerate(blows, start=1):
            for k in range(BLOCK):
                vals = ",".join(f"{v:.6e}" for v in acc[:, k])
                f.write(f"{b},{k / FS:.6f},{force[k]:.6e},{vals}\n")
    truth = [{"freq_hz": m["freq_hz"], "zeta": m["zeta"]} for m in modes]
    with open(os.path.join(out_dir, f"{name}_truth.json"), "w") as f:
        json.dump(truth, f)
    return path, truth, blows


def h1(blows):
    """H1 FRFs (channels x lines) over all blows, rectangular window, and the frequency axis."""
    sff, sfx = 0.0, 0.0
    for force, acc in blows:
        fw = np.fft.rfft(force)
        xw = np.fft.rfft(acc, axis=1)
        sff = sff + np.abs(fw) ** 2
        sfx = sfx + np.conj(fw)[None, :] * xw
    return np.fft.rfftfreq(BLOCK, 1.0 / FS), sfx / sff[None, :]


if __name__ == "__main__":
    out, kind, snr, seed = sys.argv[1], sys.argv[2], float(sys.argv[3]), int(sys.argv[4])
    double = len(sys.argv) > 5 and sys.argv[5] == "double"
    os.makedirs(out, exist_ok=True)
    p, truth, _ = write_case(out, f"{kind}_{int(snr)}db_s{seed}", kind, snr, seed, double)
    print(p, truth)
