"""Cross-check of `spindle modal --json` against sdypy-EMA (PyPI), both
without a hint of where the modes are.

Synthetic tests come from `gen_hammer.py` (not spindle's generator): spindle
reads the CSV through its documented ingest; sdypy gets H1 FRFs computed
here with numpy from the same samples (force window 20 ms after the trigger,
as spindle's default), on the band spindle chose. The measured ModeLAB beam:
spindle reads the text exports, sdypy the same FRFs parsed here.

sdypy-EMA: its LSCF (`get_poles`, orders up to 60), its stable poles
(frequency within 1 %, damping within 10 % of the previous order) clustered
automatically (scipy average linkage, 1 % in log frequency, clusters in at
least 30 % of the orders), the cluster medians as seeds of
`select_closest_poles`.

    pip install sdypy-EMA==0.31.0
    cargo build --release --bin spindle
    python3 bench/modal/compare_sdypy.py --seeds 20 2>/dev/null > bench/modal/RESULTS.md
"""
import argparse
import gzip
import glob
import json
import os
import subprocess
import sys
import tempfile
import time
import warnings

import numpy as np
from scipy.cluster.hierarchy import fcluster, linkage
from sdypy import EMA

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import gen_hammer  # noqa: E402

warnings.filterwarnings("ignore")
ORDER = 60
# a run that takes longer failed (a hang is a bug, not a slow fit)
TIMEOUT_S = 120
# (kind, snr_db, double hit, frequency target, damping target)
CASES = [
    ("weak", 20.0, True, 0.002, 0.10),
    ("triple", 30.0, False, 0.002, 0.10),
    ("weak", 40.0, False, 0.001, 0.02),
    ("triple", 40.0, False, 0.001, 0.02),
    ("triple", 20.0, True, 0.002, 0.10),
]
BEAM_REF = ([111.993, 306.852, 596.367, 974.179], [1.4e-4, 1.2e-4, 1.0e-4, 1.2e-4])


def sdypy_fit(freq, h, lower, upper):
    """sdypy-EMA LSCF with automatically clustered seeds: (freqs, zetas, seconds)."""
    t0 = time.time()
    m = EMA.Model(frf=h, freq=freq, lower=lower, upper=upper, pol_order_high=ORDER, frf_form="accelerance")
    m.get_poles(show_progress=False)
    pts = []
    for k in range(1, len(m.pole_freq)):
        prev_f, prev_x = np.asarray(m.pole_freq[k - 1]), np.asarray(m.pole_xi[k - 1])
        if len(prev_f) == 0:
            continue
        for f, x in zip(m.pole_freq[k], m.pole_xi[k]):
            if not (lower * 1.01 < f < upper * 0.99 and 0 < x < 0.3):
                continue
            j = int(np.argmin(np.abs(prev_f - f)))
            if abs(prev_f[j] - f) < 0.01 * f and abs(prev_x[j] - x) < 0.1 * x:
                pts.append(f)
    seeds = []
    if len(pts) >= 2:
        labels = fcluster(linkage(np.log(np.asarray(pts))[:, None], method="average"), t=0.01, criterion="distance")
        for lab in np.unique(labels):
            members = np.asarray(pts)[labels == lab]
            if len(members) >= 0.3 * len(m.pole_freq):
                seeds.append(float(np.median(members)))
    if not seeds:
        return [], [], time.time() - t0
    m.select_closest_poles(sorted(seeds), f_window=2)
    return list(m.nat_freq), list(m.nat_xi), time.time() - t0


def spindle_fit(binary, files, out, config=None):
    """`spindle modal --json`: (freqs, zetas, band, seconds)."""
    cmd = [binary, "modal", *files, "--out", out, "--json"]
    if config:
        cmd += ["--config", config]
    t0 = time.time()
    try:
        res = subprocess.run(cmd, capture_output=True, text=True, timeout=TIMEOUT_S)
    except subprocess.TimeoutExpired:
        raise RuntimeError(f"no result within {TIMEOUT_S} s")
    seconds = time.time() - t0
    if res.returncode != 0:
        raise RuntimeError(res.stderr.strip().splitlines()[-1] if res.stderr.strip() else f"exit {res.returncode}")
    doc = json.loads(res.stdout)
    modes = sorted(doc["modes"], key=lambda m: m["freq_hz"])
    return [m["freq_hz"] for m in modes], [m["zeta"] for m in modes], tuple(doc["recordings"][0]["band_hz"]), seconds


def match(ref_f, found_f):
    """Found index per reference mode (None: missed): nearest first, within 3 % and half the gap to the next reference."""
    tol = []
    for i, f0 in enumerate(ref_f):
        gaps = [abs(f0 - g) for j, g in enumerate(ref_f) if j != i]
        tol.append(min([0.03 * f0] + [0.5 * g for g in gaps]))
    pairs = sorted((abs(f - f0), i, k) for i, f0 in enumerate(ref_f) for k, f in enumerate(found_f) if abs(f - f0) <= tol[i])
    out, used = [None] * len(ref_f), set()
    for _, i, k in pairs:
        if out[i] is None and k not in used:
            out[i] = k
            used.add(k)
    return out


def windowed_h1(blows):
    """H1 of the blows with the force kept from 10 ms before to 20 ms after the trigger (10 % of the peak)."""
    fs = gen_hammer.FS
    cut = []
    for force, acc in blows:
        trig = int(np.argmax(np.abs(force) >= 0.1 * np.abs(force).max()))
        w = np.zeros_like(force)
        w[max(0, trig - int(0.01 * fs)) : trig + int(0.02 * fs)] = 1.0
        cut.append((force * w, acc))
    return gen_hammer.h1(cut)


class Tally:
    """Per-mode errors and counts of one tool over the seeds of one case."""

    def __init__(self, n_modes):
        self.missed = [0] * n_modes
        self.ef = [[] for _ in range(n_modes)]
        self.ez = [[] for _ in range(n_modes)]
        self.spurious = 0
        self.ok_seeds = 0
        self.seconds = []

    def add(self, ref, found, tol_f, tol_z, seconds):
        idx = match(ref[0], found[0])
        ok = all(k is not None for k in idx) and len(found[0]) == len(ref[0])
        self.spurious += len(found[0]) - sum(k is not None for k in idx)
        for r, k in enumerate(idx):
            if k is None:
                self.missed[r] += 1
                continue
            ef = abs(found[0][k] - ref[0][r]) / ref[0][r]
            ez = abs(found[1][k] - ref[1][r]) / ref[1][r]
            self.ef[r].append(ef)
            self.ez[r].append(ez)
            ok = ok and ef <= tol_f and ez <= tol_z
        self.ok_seeds += ok
        self.seconds.append(seconds)


def pct(v, digits):
    return f"{100 * v:.{digits}f} %" if v is not None else "-"


def case_table(kind, snr, double, tol_f, tol_z, seeds, binary, work):
    n = len(gen_hammer.STRUCTURES[kind][0])
    tallies = {"spindle": Tally(n), "sdypy": Tally(n)}
    failures = []
    for seed in seeds:
        name = f"{kind}_{int(snr)}db{'_double' if double else ''}_s{seed}"
        path, truth, blows = gen_hammer.write_case(work, name, kind, snr, seed, double)
        ref = ([t["freq_hz"] for t in truth], [t["zeta"] for t in truth])
        try:
            sf, sz, band, s_sec = spindle_fit(binary, [path], os.path.join(work, name))
        except RuntimeError as e:
            sf, sz, s_sec = [], [], float("nan")
            band = (0.5, 0.5 * gen_hammer.FS)
            failures.append(f"spindle, seed {seed}: {e}")
        freq, h = windowed_h1(blows)
        sel = (freq >= band[0]) & (freq <= band[1])
        df, dz, d_sec = sdypy_fit(freq[sel], h[:, sel], band[0], band[1])
        for tool, found, sec in (("spindle", (sf, sz), s_sec), ("sdypy", (df, dz), d_sec)):
            before = tallies[tool].ok_seeds
            tallies[tool].add(ref, found, tol_f, tol_z, sec)
            if tallies[tool].ok_seeds == before:
                got = ", ".join(f"{f:.3f} Hz / {z:.4f}" for f, z in zip(*found))
                failures.append(f"{tool}, seed {seed}: {got}")
        os.remove(path)
    title = {"weak": "weak mode (mode 2 in 3 of 24 channels, peak 25 % below mode 1)", "triple": "three modes within 7 % (modes 2-4, 1-2 % damping, 0.5 Hz lines)"}[kind]
    print(f"## {title}, {snr:g} dB SNR{', 4 blows, blow 2 double hit' if double else ', 3 blows'}\n")
    print(f"seeds {seeds[0]}-{seeds[-1]}; band chosen by spindle (hammer spectrum within 20 dB), "
          f"e.g. {band[0]:g}-{band[1]:g} Hz; target {100 * tol_f:g} % in frequency, {100 * tol_z:g} % in damping\n")
    print("| tool | seeds all modes within target | missed (of seeds x modes) | spurious | worst f err | median f err | worst zeta err | median zeta err | mean time |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for tool, t in tallies.items():
        ef = [e for es in t.ef for e in es]
        ez = [e for es in t.ez for e in es]
        print(f"| {tool} | {t.ok_seeds} / {len(seeds)} | {sum(t.missed)} / {len(seeds) * n} | {t.spurious} | "
              f"{pct(max(ef) if ef else None, 3)} | {pct(float(np.median(ef)) if ef else None, 3)} | "
              f"{pct(max(ez) if ez else None, 1)} | {pct(float(np.median(ez)) if ez else None, 1)} | {np.nanmean(t.seconds):.2f} s |")
    print("\nper mode (nominal frequency; missed, worst f err, worst zeta err):\n")
    print("| mode | nominal f [Hz] | spindle missed | spindle f | spindle zeta | sdypy missed | sdypy f | sdypy zeta |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for r, f0 in enumerate(gen_hammer.STRUCTURES[kind][0]):
        cells = [str(r + 1), f"{f0:g}"]
        for t in tallies.values():
            cells += [str(t.missed[r]), pct(max(t.ef[r]) if t.ef[r] else None, 3), pct(max(t.ez[r]) if t.ez[r] else None, 1)]
        print("| " + " | ".join(cells) + " |")
    for tool in tallies:
        off = [f for f in failures if f.startswith(tool + ",")]
        if off:
            print(f"\n{tool} off target in {len(off)} seeds (found frequency / damping):\n")
            for f in off[:4]:
                print(f"- {f}")
            if len(off) > 4:
                print(f"- ... {len(off) - 4} more")
    print()


def read_beam(folder):
    """The beam's nine text FRF exports: (files, freq, h)."""
    files = sorted(glob.glob(os.path.join(folder, "ASCII*", "Hxysv*.txt.gz")))
    hs, freq = [], None
    for f in files:
        with gzip.open(f, "rt", encoding="latin-1") as fh:
            rows = [line.split("\t") for line in fh.read().splitlines()[9:] if line.strip()]
        a = np.array([[float(v) for v in r[:3]] for r in rows])
        freq = a[:, 0]
        hs.append(a[:, 1] + 1j * a[:, 2])
    return files, freq, np.array(hs)


def beam_table(folder, binary, work):
    files, freq, h = read_beam(folder)
    config = os.path.join(work, "beam.toml")
    with open(config, "w") as f:
        f.write("[fit]\nband_hz = [65.0, 1000.0]\n")
    sf, sz, band, s_sec = spindle_fit(binary, files, os.path.join(work, "beam"), config)
    sel = (freq >= 65.0) & (freq <= 1000.0)
    df, dz, d_sec = sdypy_fit(freq[sel], h[:, sel], 65.0, 1000.0)
    print("## measured ModeLAB beam (9 FRFs, 65-1000 Hz, shared/datasets/modal/modelab_beam)\n")
    print(f"spindle {len(sf)} modes in {s_sec:.2f} s, sdypy {len(df)} modes in {d_sec:.2f} s; "
          "reference: the dataset README (itself from sdypy-EMA told the frequencies)\n")
    print("| mode | ref f [Hz] | spindle f [Hz] | err | sdypy f [Hz] | err | ref zeta | spindle zeta | err | sdypy zeta | err |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    ms, mp = match(BEAM_REF[0], sf), match(BEAM_REF[0], df)
    for r, (f0, z0) in enumerate(zip(*BEAM_REF)):
        cells = [str(r + 1), f"{f0:.3f}"]
        for k, ff in ((ms[r], sf), (mp[r], df)):
            cells += [f"{ff[k]:.4f}", pct(abs(ff[k] - f0) / f0, 4)] if k is not None else ["missed", "-"]
        cells.append(f"{z0:.2g}")
        for k, zz in ((ms[r], sz), (mp[r], dz)):
            cells += [f"{zz[k]:.4g}", pct(abs(zz[k] - z0) / z0, 1)] if k is not None else ["missed", "-"]
        print("| " + " | ".join(cells) + " |")
    extra_s = [f"{f:.2f}" for k, f in enumerate(sf) if k not in ms]
    extra_d = [f"{f:.2f}" for k, f in enumerate(df) if k not in mp]
    print(f"\nmodes beyond the four: spindle {extra_s or 'none'}, sdypy {extra_d or 'none'}\n")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--spindle", default="target/release/spindle")
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--first-seed", type=int, default=1)
    ap.add_argument("--beam", default=os.environ.get("SPINDLE_SHARED", "/work/shared") + "/datasets/modal/modelab_beam")
    ap.add_argument("--only", default=None, help="kind_snr (e.g. triple_30) to run one case")
    args = ap.parse_args()
    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    print("# spindle modal vs sdypy-EMA 0.31.0, both without hints\n")
    print("Generated by `python3 bench/modal/compare_sdypy.py --seeds", args.seeds, "` (see its docstring).")
    print("Synthetic tests: `bench/modal/gen_hammer.py` (scipy, independent of spindle's generator),")
    print("24 channels (8 points x 3 axes), 1024 Hz, 2048 samples per blow (0.5 Hz lines),")
    print("half-sine hammer pulses of about 4 ms, noise at the given SNR on every channel")
    print("(force included), time stamps printed to 6 decimals. spindle reads the CSV")
    print("(`spindle modal FILE --out DIR --json`); sdypy gets H1 FRFs computed in numpy from")
    print("the same samples. A mode counts as found when within 3 % and half the gap to its")
    print("neighbour; everything else found is spurious.\n")
    with tempfile.TemporaryDirectory() as work:
        for kind, snr, double, tol_f, tol_z in CASES:
            if args.only and args.only != f"{kind}_{int(snr)}":
                continue
            case_table(kind, snr, double, tol_f, tol_z, seeds, args.spindle, work)
        if not args.only and os.path.isdir(args.beam):
            beam_table(args.beam, args.spindle, work)
        elif not args.only:
            print(f"## measured ModeLAB beam\n\nskipped: {args.beam} not found\n")


if __name__ == "__main__":
    main()
