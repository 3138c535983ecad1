#!/usr/bin/env python3
"""Compare spindle-sequence with LKH-3 (the `elkai` package) on the same instances in one run.

Instances: the TSPLIB and GTSPLIB files of ../shared/datasets/ plus seeded random uniform
EUC_2D instances (n = 200, 500, 1000; the 1,000-node TSPLIB instances are not in the shared
datasets). Both tours are re-measured here with an independent implementation of the TSPLIB
distance functions. Ours comes from the example binary `solve_tsplib` (JSON per file).

Usage (from the repository root):
    CARGO_TARGET_DIR=/work/target-sequence cargo build --release -p spindle-sequence --example solve_tsplib
    python3 bench/sequence/compare_lkh.py [--ours PATH] [--time-limit 10] [--lkh-runs 1] > bench/sequence/RESULTS.md
LKH-3 is research-only licensed: a benchmark to compare against, never a dependency.
"""

import argparse
import json
import math
import os
import random
import subprocess
import sys
import tempfile
import time

from elkai import _elkai

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SHARED = os.path.join(os.path.dirname(ROOT), "shared", "datasets")
OPTIMA = {"ulysses22": 7013, "eil51": 426, "berlin52": 7542, "kroA100": 21282,
          "11eil51": 174, "11berlin52": 4040, "20kroA100": 9711}


def parse(text):
    """Header, coordinates and GTSP sets of a coordinate-based TSPLIB file."""
    head, coords, sets, section = {}, [], [], None
    for line in text.splitlines():
        line = line.strip()
        if not line or line == "EOF":
            continue
        if line[0].isalpha():
            key, _, value = line.partition(":")
            key = key.strip().upper()
            section = key if key.endswith("_SECTION") else None
            if not section:
                head[key] = value.strip()
            continue
        nums = line.split()
        if section == "NODE_COORD_SECTION":
            coords.append((float(nums[1]), float(nums[2])))
        elif section == "GTSP_SET_SECTION":
            sets.append([int(v) - 1 for v in nums[1:] if v != "-1"])
    return head, coords, sets


def distance_fn(kind, pts):
    if kind == "EUC_2D":
        return lambda i, j: int(math.dist(pts[i], pts[j]) + 0.5)
    if kind == "GEO":
        def rad(x):
            deg = int(x)
            return 3.141592 * (deg + 5.0 * (x - deg) / 3.0) / 180.0
        ll = [(rad(x), rad(y)) for x, y in pts]

        def geo(i, j):
            q1 = math.cos(ll[i][1] - ll[j][1])
            q2 = math.cos(ll[i][0] - ll[j][0])
            q3 = math.cos(ll[i][0] + ll[j][0])
            return int(6378.388 * math.acos(0.5 * ((1 + q1) * q2 - (1 - q1) * q3)) + 1.0)
        return geo
    raise ValueError(kind)


def tour_length(d, tour):
    return sum(d(tour[k], tour[(k + 1) % len(tour)]) for k in range(len(tour)))


def random_instance(n, folder):
    rng = random.Random(n)
    path = os.path.join(folder, f"rand{n}.tsp")
    with open(path, "w") as f:
        f.write(f"NAME : rand{n}\nTYPE : TSP\nDIMENSION : {n}\nEDGE_WEIGHT_TYPE : EUC_2D\nNODE_COORD_SECTION\n")
        for i in range(n):
            f.write(f"{i + 1} {rng.randint(0, 10000)} {rng.randint(0, 10000)}\n")
        f.write("EOF\n")
    return path


def run_lkh(text, runs):
    t0 = time.perf_counter()
    tour = _elkai.solve_problem(f"RUNS = {runs}\nPROBLEM_FILE = :stdin:\n", text)
    return [v - 1 for v in tour], time.perf_counter() - t0


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--ours", default="/work/target-sequence/release/examples/solve_tsplib")
    ap.add_argument("--time-limit", type=float, default=10.0)
    ap.add_argument("--lkh-runs", type=int, default=1)
    args = ap.parse_args()
    tmp = tempfile.mkdtemp()
    files = [os.path.join(SHARED, "tsplib", f"{n}.tsp") for n in ("ulysses22", "eil51", "berlin52", "kroA100")]
    files += [random_instance(n, tmp) for n in (200, 500, 1000)]
    files += [os.path.join(SHARED, "gtsp", f"{n}.gtsp") for n in ("11eil51", "11berlin52", "20kroA100")]
    print("# spindle-sequence vs LKH-3 (elkai), same machine, same run\n")
    print(f"Command: `python3 bench/sequence/compare_lkh.py --time-limit {args.time_limit} --lkh-runs {args.lkh_runs}`; "
          f"host load average at start: {os.getloadavg()[0]:.1f} (2 cores shared by several engineers: wall times are noisy).\n")
    print("| instance | n | optimum | ours length | ours s | ours proof (bound, gap) | LKH-3 length | LKH-3 s | ours / LKH-3 |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for path in files:
        if not os.path.exists(path):
            print(f"| {os.path.basename(path)} | skipped: file not found | | | | | | | |")
            continue
        text = open(path).read()
        head, pts, sets = parse(text)
        name = os.path.basename(path).rsplit(".", 1)[0]
        d = distance_fn(head["EDGE_WEIGHT_TYPE"], pts)
        out = subprocess.run([args.ours, "--time-limit", str(args.time_limit), path], capture_output=True, text=True, check=True)
        ours = json.loads(out.stdout)
        ours_len = tour_length(d, ours["tour"])
        assert ours_len == ours["length"], (name, ours_len, ours["length"])
        try:
            lkh_tour, lkh_s = run_lkh(text, args.lkh_runs)
            if sets:
                lkh_tour = [v for v in lkh_tour if v < len(pts)]
            lkh_len = tour_length(d, lkh_tour)
            lkh_cols = f"{lkh_len} | {lkh_s:.3f} | {ours_len / lkh_len:.4f}"
        except Exception as e:  # LKH-3 through elkai may refuse a problem type
            lkh_cols = f"n/a ({type(e).__name__}) | | "
        proof = "n/a (GTSP heuristic)" if sets else (
            "optimal (proven)" if ours["optimal"] else f"{ours['lower_bound']:.0f}, {100 * ours['gap']:.2f} %")
        print(f"| {name} | {len(pts)} | {OPTIMA.get(name, '?')} | {ours_len:.0f} | {ours['seconds']:.3f} | {proof} | {lkh_cols} |")
        sys.stdout.flush()


if __name__ == "__main__":
    main()
