#!/usr/bin/env python3
"""Compare spindle-sequence with LKH-3 (the `elkai` package) on the same instances in one run.

Instances: seeded random instances generated here, uniform and clustered EUC_2D (n = 150 to
1,000), the TSPLIB files of ../shared/datasets/ when present, and GTSP instances: the shared
20kroA100 (reference value 9711) and generated 100-node, 20-set ones. Both tours are re-measured
here with an independent implementation of the TSPLIB distance functions. Ours comes from the
example binary `solve_tsplib` (JSON per file, with `best_found_at_s` and `stop_rule`).

Time budget of ours: TSP instances up to 200 nodes get `--time-limit` (the proof target is
10 s); larger ones get twice LKH-3's time on the same instance (the target: within 0.5 % of
LKH-3's length in at most 2x its time). "ours at LKH length" is the time at which ours found
its final tour when that tour is as short as LKH-3's (it reached LKH-3's length no later).

"ours CPU s" is the CPU time of our process (the machine is shared: wall time is inflated by
the load). `--tsplib-dir DIR` adds every .tsp file of DIR (further TSPLIB instances, kept out of
the repository; no package registry reachable from here ships the TSPLIB files).

Usage (from the repository root):
    pip install elkai
    cargo build --release -p spindle-sequence --example solve_tsplib
    python3 bench/sequence/compare_lkh.py [--ours PATH] [--time-limit 10] [--lkh-runs 1] > bench/sequence/RESULTS.md
LKH-3 is research-only licensed: a benchmark to compare against, never a dependency.
"""

import argparse
import json
import math
import os
import random
import resource
import subprocess
import sys
import tempfile
import time

from elkai import _elkai

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SHARED = os.path.join(os.path.dirname(ROOT), "shared", "datasets")
# Published optima (TSPLIB) of the instances named here, and GTSPLIB reference values.
OPTIMA = {"ulysses22": 7013, "eil51": 426, "berlin52": 7542, "kroA100": 21282, "kroB100": 22141,
          "st70": 675, "eil76": 538, "pr76": 108159, "rat99": 1211, "lin105": 14379, "pr107": 44303,
          "pr124": 59030, "bier127": 118282, "ch130": 6110, "pr136": 96772, "pr144": 58537,
          "ch150": 6528, "kroA150": 26524, "kroB150": 26130, "pr152": 73682, "u159": 42080,
          "rat195": 2323, "d198": 15780, "kroA200": 29368, "kroB200": 29437,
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


def write_tsplib(path, name, pts, sets=None):
    kind = "GTSP" if sets else "TSP"
    with open(path, "w") as f:
        f.write(f"NAME : {name}\nTYPE : {kind}\nDIMENSION : {len(pts)}\n")
        if sets:
            f.write(f"GTSP_SETS : {len(sets)}\n")
        f.write("EDGE_WEIGHT_TYPE : EUC_2D\nNODE_COORD_SECTION\n")
        for i, (x, y) in enumerate(pts):
            f.write(f"{i + 1} {x} {y}\n")
        if sets:
            f.write("GTSP_SET_SECTION\n")
            for k, s in enumerate(sets):
                f.write(f"{k + 1} {' '.join(str(v + 1) for v in s)} -1\n")
        f.write("EOF\n")
    return path


def uniform(n, folder):
    rng = random.Random(n)
    pts = [(rng.randint(0, 10000), rng.randint(0, 10000)) for _ in range(n)]
    return write_tsplib(os.path.join(folder, f"uni{n}.tsp"), f"uni{n}", pts)


def clustered(n, folder):
    """DIMACS-challenge style: n / 10 Gaussian blobs of points (sigma 300) in a 10^4 square."""
    rng = random.Random(1000 + n)
    centres = [(rng.uniform(0, 10000), rng.uniform(0, 10000)) for _ in range(max(1, n // 10))]
    pts = []
    for _ in range(n):
        cx, cy = rng.choice(centres)
        pts.append((int(rng.gauss(cx, 300)), int(rng.gauss(cy, 300))))
    return write_tsplib(os.path.join(folder, f"clu{n}.tsp"), f"clu{n}", pts)


def gtsp(seed, folder):
    """100 uniform points in 20 sets of 5 chosen at random."""
    rng = random.Random(seed)
    pts = [(rng.randint(0, 10000), rng.randint(0, 10000)) for _ in range(100)]
    ids = list(range(100))
    rng.shuffle(ids)
    sets = [sorted(ids[5 * k:5 * k + 5]) for k in range(20)]
    name = f"20gen100s{seed}"
    return write_tsplib(os.path.join(folder, f"{name}.gtsp"), name, pts, sets)


def run_lkh(text, runs):
    t0 = time.perf_counter()
    tour = _elkai.solve_problem(f"RUNS = {runs}\nPROBLEM_FILE = :stdin:\n", text)
    return [v - 1 for v in tour], time.perf_counter() - t0


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--ours", default=os.path.join(ROOT, "target", "release", "examples", "solve_tsplib"))
    ap.add_argument("--time-limit", type=float, default=10.0)
    ap.add_argument("--lkh-runs", type=int, default=1)
    ap.add_argument("--only", default="", help="comma-separated instance names to run")
    ap.add_argument("--tsplib-dir", default="", help="a folder of further TSPLIB .tsp files to run (not in the repo)")
    args = ap.parse_args()
    tmp = tempfile.mkdtemp()
    files = [os.path.join(SHARED, "tsplib", f"{n}.tsp") for n in ("eil51", "kroA100")]
    if args.tsplib_dir:
        files += sorted(os.path.join(args.tsplib_dir, f) for f in os.listdir(args.tsplib_dir) if f.endswith(".tsp"))
    files += [uniform(n, tmp) for n in (150, 175, 200)]
    files += [clustered(n, tmp) for n in (150, 200)]
    files += [uniform(n, tmp) for n in (500, 1000)]
    files += [clustered(1000, tmp)]
    files += [os.path.join(SHARED, "gtsp", "20kroA100.gtsp")]
    files += [gtsp(s, tmp) for s in (1, 2)]
    only = {o for o in args.only.split(",") if o}
    print("# spindle-sequence vs LKH-3 (elkai), same machine, same run\n")
    extra = f" --tsplib-dir {args.tsplib_dir}" if args.tsplib_dir else ""
    print(f"Command: `python3 bench/sequence/compare_lkh.py --time-limit {args.time_limit} --lkh-runs {args.lkh_runs}{extra}`; "
          f"host load average at start: {os.getloadavg()[0]:.1f} (2 cores shared by several engineers: wall times are noisy).\n")
    print("| instance | n | optimum | ours length | ours s | ours CPU s | ours best found at s | stop rule | ours bound, gap | "
          "LKH-3 length | LKH-3 s | ours / LKH-3 | ours at LKH length, s |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for path in files:
        name = os.path.basename(path).rsplit(".", 1)[0]
        if only and name not in only:
            continue
        if not os.path.exists(path):
            print(f"| {name} | skipped: file not found | | | | | | | | | | | |")
            continue
        text = open(path).read()
        head, pts, sets = parse(text)
        d = distance_fn(head["EDGE_WEIGHT_TYPE"], pts)
        lkh_len, lkh_s = None, None
        if not sets:
            lkh_tour, lkh_s = run_lkh(text, args.lkh_runs)
            lkh_len = tour_length(d, lkh_tour)
        limit = args.time_limit if sets or len(pts) <= 200 else max(2.0 * lkh_s, 0.1)
        cpu0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        out = subprocess.run([args.ours, "--time-limit", f"{limit:.3f}", path], capture_output=True, text=True, check=True)
        cpu1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = cpu1.ru_utime + cpu1.ru_stime - cpu0.ru_utime - cpu0.ru_stime
        ours = json.loads(out.stdout)
        ours_len = tour_length(d, ours["tour"])
        assert ours_len == ours["length"], (name, ours_len, ours["length"])
        if sets:
            proof = "n/a (GTSP)"
            lkh_cols = "n/a (elkai has no GTSP) | | |"
        else:
            proof = "optimal (proven)" if ours["optimal"] else f"{ours['lower_bound']:.0f}, {100 * ours['gap']:.2f} %"
            reached = f"{ours['best_found_at_s']:.3f}" if ours_len <= lkh_len else "not reached"
            lkh_cols = f"{lkh_len} | {lkh_s:.3f} | {ours_len / lkh_len:.4f} | {reached}"
        print(f"| {name} | {len(pts)} | {OPTIMA.get(name, '?')} | {ours_len:.0f} | {ours['seconds']:.3f} | {cpu:.3f} | "
              f"{ours['best_found_at_s']:.3f} | {ours['stop_rule']} | {proof} | {lkh_cols} |")
        sys.stdout.flush()


if __name__ == "__main__":
    main()
