"""Writes NI TDMS test fixtures with npTDMS (an independent implementation)
for stages/modal/tests/tdms_nptdms.rs. Deterministic formulas, no
randomness: the Rust test recomputes the same values and compares.

- nptdms_hammer.tdms: 2 blows as groups `blow1`, `blow2`, each with a force
  channel in volts (`sensitivity_mv_per_unit`), an accelerometer in m/s^2
  (float64) and one in volts as int16 counts (`NI_Sensitivity`), each blow written in two segments (the
  second carrying only raw data, indices reused).
- nptdms_continuous.tdms: one group (a continuous record), channel `hammer` in N.
- nptdms_no_force.tdms: accelerometers only.
- nptdms_truncated.tdms: nptdms_hammer.tdms cut inside its last segment.

    pip install npTDMS==1.14.0
    python3 bench/modal/make_tdms_fixtures.py stages/modal/tests/data
"""
import os
import sys

import numpy as np
from nptdms import ChannelObject, GroupObject, RootObject, TdmsWriter

out = sys.argv[1] if len(sys.argv) > 1 else "stages/modal/tests/data"
os.makedirs(out, exist_ok=True)
FS = 2048.0
N = 64


def signals(blow):
    """force [V], acc p1 x [m/s^2], acc p2 z [counts] of one blow (same formulas in the Rust test)."""
    k = np.arange(N)
    force = np.where(k < 4, (blow + 1) * 0.05 * np.sin(np.pi * k / 4), 0.0)
    acc1 = 0.5 * np.sin(2 * np.pi * 100.0 * k / FS) * np.exp(-k / 20.0) * blow
    acc2 = np.round(1000 * np.cos(2 * np.pi * 50.0 * k / FS))
    return force, acc1, acc2


def channels(group, blow, half):
    force, acc1, acc2 = signals(blow)
    sl = slice(0, N // 2) if half == 0 else slice(N // 2, N)
    common = {"wf_increment": 1.0 / FS, "wf_start_offset": 0.0}
    return [
        ChannelObject(group, "force", force[sl], properties={**common, "unit_string": "V", "sensitivity_mv_per_unit": 2.25}),
        ChannelObject(group, "acc_p1_x", acc1[sl], properties={**common, "unit_string": "m/s^2"}),
        ChannelObject(group, "p2_z", acc2[sl].astype(np.int16), properties={**common, "unit_string": "V", "NI_Sensitivity": 1000.0}),
    ]


with TdmsWriter(os.path.join(out, "nptdms_hammer.tdms")) as w:
    w.write_segment([RootObject(properties={"name": "hammer test"})])
    for blow in (1, 2):
        g = f"blow{blow}"
        w.write_segment([GroupObject(g, properties={"blow": blow})] + channels(g, blow, 0))
        w.write_segment(channels(g, blow, 1))

with TdmsWriter(os.path.join(out, "nptdms_continuous.tdms")) as w:
    force, acc1, _ = signals(1)
    common = {"wf_increment": 1.0 / FS, "unit_string": "N"}
    w.write_segment([
        ChannelObject("run", "hammer", force * 100, properties=common),
        ChannelObject("run", "acc_tip_y", acc1, properties={**common, "unit_string": "m/s^2"}),
    ])

with TdmsWriter(os.path.join(out, "nptdms_no_force.tdms")) as w:
    _, acc1, _ = signals(1)
    w.write_segment([ChannelObject("run", "acc_p1_x", acc1, properties={"wf_increment": 1.0 / FS})])

data = open(os.path.join(out, "nptdms_hammer.tdms"), "rb").read()
open(os.path.join(out, "nptdms_truncated.tdms"), "wb").write(data[: len(data) - 40])
