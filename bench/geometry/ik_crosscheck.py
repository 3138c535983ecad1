"""Cross-check of `spindle robot MODEL ik` against the Robotics Toolbox for
Python (roboticstoolbox-python, pip), an independent implementation.

For the toolbox's DH models of the UR5 (standard DH, three parallel axes)
and the Panda (modified DH, 7 axes), the script writes our TOML model from
the toolbox's DH table, then for seeded random in-limit configurations:

- the toolbox's FK gives the pose; our CLI returns every IK solution;
- the toolbox's FK of every solution we return must reach the pose (1e-9);
- UR5: the source configuration must be among our solutions, and so must
  the toolbox's own numeric solution (ikine_LM from a random start) when it
  converges within the limits (refined by Gauss-Newton steps first: it stops
  at ~1e-6 m of FK error).

    pip install roboticstoolbox-python
    cargo build --release -p spindle
    python3 bench/geometry/ik_crosscheck.py [target/release/spindle] [poses]
"""

import json
import math
import subprocess
import sys
import tempfile

import numpy as np
import roboticstoolbox as rtb
from spatialmath import SE3

SPINDLE = sys.argv[1] if len(sys.argv) > 1 else "target/release/spindle"
POSES = int(sys.argv[2]) if len(sys.argv) > 2 else 100


def toml_of(robot, name):
    """Our robot model file from the toolbox's DH table and tool."""
    lines = [f'name = "{name}"', f'convention = "{"modified" if robot.mdh else "standard"}"']
    for link in robot.links:
        lo, hi = (link.qlim if link.qlim is not None else (-2 * math.pi, 2 * math.pi))
        lines += [
            "[[joints]]",
            f"a_mm = {float(link.a) * 1e3!r}",
            f"alpha_deg = {math.degrees(float(link.alpha))!r}",
            f"d_mm = {float(link.d) * 1e3!r}",
            f"theta_offset_deg = {math.degrees(float(link.offset))!r}",
            f"limits_deg = [{math.degrees(float(lo))!r}, {math.degrees(float(hi))!r}]",
            "speed_deg_s = 180",
        ]
    t = robot.tool
    rpy = t.rpy(order="zyx")  # roll, pitch, yaw with R = Rz(yaw) Ry(pitch) Rx(roll)
    xyz = [float(v) * 1e3 for v in t.t]
    lines += [
        "[tool]",
        f"xyz_mm = [{', '.join(repr(v) for v in xyz)}]",
        f"rpy_deg = [{', '.join(repr(math.degrees(float(a))) for a in rpy)}]",
        "r_tool_mm = 100",
    ]
    return "\n".join(lines) + "\n"


def ik(model_file, pose):
    xyz = [float(v) * 1e3 for v in pose.t]
    rpy = [math.degrees(float(a)) for a in pose.rpy(order="zyx")]
    out = subprocess.run(
        [SPINDLE, "robot", model_file, "ik", "--pose-mm", ",".join(map(repr, xyz)),
         "--rpy-deg", ",".join(map(repr, rpy)), "--json"],
        capture_output=True, text=True)
    answer = json.loads(out.stdout)
    return answer, [np.radians(s["joints_deg"]) for s in answer["solutions"]]


def refine(robot, q, pose):
    """Gauss-Newton steps on a toolbox solution: ikine_LM stops at ~1e-6 m of FK error."""
    for _ in range(8):
        t = robot.fkine(q)
        rot = 0.5 * sum(np.cross(t.R[:, i], pose.R[:, i]) for i in range(3))
        q = q + np.linalg.pinv(robot.jacob0(q)) @ np.r_[pose.t - t.t, rot]
    return q


def among(q, solutions, tol=1e-6):
    return any(np.all(np.abs((s - q + math.pi) % (2 * math.pi) - math.pi) < tol) for s in solutions)


def check(robot, name, complete):
    rng = np.random.default_rng(7)
    lo, hi = robot.qlim[0], robot.qlim[1]
    with tempfile.NamedTemporaryFile("w", suffix=".toml", delete=False) as f:
        f.write(toml_of(robot, name))
        model_file = f.name
    worst, missing, toolbox_found, toolbox_missing, solver = 0.0, 0, 0, 0, None
    for _ in range(POSES):
        q = lo + (hi - lo) * (0.02 + 0.96 * rng.random(robot.n))
        pose = robot.fkine(q)
        answer, solutions = ik(model_file, pose)
        solver = answer["solver"]
        for s in solutions:
            err = np.abs(robot.fkine(s).A - pose.A).max()
            worst = max(worst, err)
        if not complete:
            continue
        missing += not among(q, solutions)
        sol = robot.ikine_LM(pose, q0=lo + (hi - lo) * rng.random(robot.n), seed=1, tol=1e-12)
        if sol.success and np.all(sol.q >= lo) and np.all(sol.q <= hi):
            if among(refine(robot, sol.q, pose), solutions, 1e-6):
                toolbox_found += 1
            else:
                toolbox_missing += 1
    print(f"{name}: solver {solver}; {POSES} poses; worst |FK_toolbox(ours) - pose| = {worst:.1e}")
    if complete:
        print(f"  source configuration missing in {missing} poses; toolbox ikine_LM solutions "
              f"among ours: {toolbox_found}, not among ours: {toolbox_missing}")
    return worst < 1e-9 and missing == 0 and toolbox_missing == 0


ok = check(rtb.models.DH.UR5(), "ur5_rtb", True)
ok &= check(rtb.models.DH.Panda(), "panda_rtb", False)
sys.exit(0 if ok else 1)
