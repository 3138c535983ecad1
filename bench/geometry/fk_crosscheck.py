"""Independent FK of the shipped DH models (plain numpy, written from the DH
definitions, not from the Rust code) -> fk_fixture.json, which the Rust test
`tests/fk_crosscheck.rs` compares against to 1e-9 m.

Standard DH: T_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i),
theta_i = sign_i * q_i + offset_i; tool = T_1 ... T_n * flange_from_tool,
flange_from_tool = Trans(xyz) * Rz(yaw) Ry(pitch) Rx(roll).

    python3 bench/geometry/fk_crosscheck.py
"""
import json
import pathlib
import tomllib

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[2]


def rx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def ry(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s, 0], [0, 1, 0, 0], [-s, 0, c, 0], [0, 0, 0, 1.0]])


def rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def trans(x, y, z):
    t = np.eye(4)
    t[:3, 3] = [x, y, z]
    return t


def fk(model, q):
    t = np.eye(4)
    modified = model["convention"] == "modified"
    for row, qi in zip(model["joints"], q):
        theta = row.get("sign", 1.0) * qi + np.radians(row.get("theta_offset_deg", 0.0))
        a, d, al = row["a_mm"] / 1e3, row["d_mm"] / 1e3, np.radians(row["alpha_deg"])
        if modified:
            t = t @ rx(al) @ trans(a, 0, 0) @ rz(theta) @ trans(0, 0, d)
        else:
            t = t @ rz(theta) @ trans(0, 0, d) @ trans(a, 0, 0) @ rx(al)
    tool = model["tool"]
    r, p, y = np.radians(tool.get("rpy_deg", [0, 0, 0]))
    x = np.array(tool["xyz_mm"]) / 1e3
    return t @ trans(*x) @ rz(y) @ ry(p) @ rx(r)


def main():
    rng = np.random.default_rng(20261213)
    out = {}
    for name in ["viper_s650", "kuka_kr180_r2500"]:
        model = tomllib.loads((ROOT / "datasets/robots" / f"{name}.toml").read_text())
        lo = np.radians([j["limits_deg"][0] for j in model["joints"]])
        hi = np.radians([j["limits_deg"][1] for j in model["joints"]])
        configs = rng.uniform(lo, hi, size=(200, len(lo)))
        poses = [fk(model, q).tolist() for q in configs]
        out[name] = {"joints_rad": configs.tolist(), "world_from_tool": poses}
    path = pathlib.Path(__file__).with_name("fk_fixture.json")
    path.write_text(json.dumps(out, indent=0))
    print(f"wrote {path} ({sum(len(v['joints_rad']) for v in out.values())} configurations), numpy {np.__version__}")


if __name__ == "__main__":
    main()
