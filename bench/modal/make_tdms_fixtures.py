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
- tdms_interleaved.tdms, tdms_big_endian.tdms: the same two blows (acc_p1_x
  as float32) written byte by byte here, interleaved / big-endian (with an
  interleaved raw-only segment per blow), checked by npTDMS's reader.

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


# npTDMS writes only little-endian, contiguous segments. Interleaved raw data
# (kTocInterleavedData) and big-endian segments (kTocBigEndian) are written
# here byte by byte from the NI file-format description, then read back with
# npTDMS's reader, which must see exactly the intended values and properties.
TOC_META, TOC_NEW_LIST, TOC_RAW, TOC_INTERLEAVED, TOC_BIG = 1 << 1, 1 << 2, 1 << 3, 1 << 5, 1 << 6
CODES = {np.dtype("float64"): 10, np.dtype("float32"): 9, np.dtype("int16"): 2}


def segment(objects, raw, toc):
    """One segment: objects = [(path, array or None, {name: value})], raw = arrays in object order."""
    import struct

    e = ">" if toc & TOC_BIG else "<"
    meta = b""
    if toc & TOC_META:
        meta = struct.pack(e + "I", len(objects))
        for path, data, props in objects:
            p = path.encode()
            meta += struct.pack(e + "I", len(p)) + p
            if data is None:
                meta += struct.pack(e + "I", 0xFFFFFFFF)
            else:
                meta += struct.pack(e + "IIIQ", 20, CODES[data.dtype], 1, len(data))
            meta += struct.pack(e + "I", len(props))
            for name, value in props.items():
                n = name.encode()
                meta += struct.pack(e + "I", len(n)) + n
                if isinstance(value, str):
                    v = value.encode()
                    meta += struct.pack(e + "II", 0x20, len(v)) + v
                elif isinstance(value, tuple):  # timestamp (seconds since 1904, 2^-64 fractions)
                    seconds, fractions = value
                    order = (e + "IQq", 0x44, fractions, seconds) if e == "<" else (e + "IqQ", 0x44, seconds, fractions)
                    meta += struct.pack(*order)
                elif isinstance(value, int):
                    meta += struct.pack(e + "Ii", 3, value)
                else:
                    meta += struct.pack(e + "Id", 10, value)
    body = b""
    if toc & TOC_INTERLEAVED:
        for k in range(len(raw[0])):
            for a in raw:
                body += a[k : k + 1].astype(a.dtype.newbyteorder(e)).tobytes()
    else:
        for a in raw:
            body += a.astype(a.dtype.newbyteorder(e)).tobytes()
    lead = b"TDSm" + struct.pack("<I", toc) + struct.pack(e + "IQQ", 4713, len(meta) + len(body), len(meta))
    return lead + meta + body


def hand_written(path, big, interleaved_first):
    """Two blows, three channels (float64, float32, int16), each blow in a metadata
    segment and a raw-only segment reusing its indices; interleaving as asked."""
    e_flag = TOC_BIG if big else 0
    out = segment([("/", None, {"name": "hammer test", "started": (3_800_000_000, 1 << 63)})], [], TOC_META | TOC_NEW_LIST | e_flag)
    for blow in (1, 2):
        force, acc1, acc2 = signals(blow)
        arrays = [force, acc1.astype(np.float32), acc2.astype(np.int16)]
        g = f"/'blow{blow}'"
        common = {"wf_increment": 1.0 / FS}
        names = [("force", {**common, "unit_string": "V", "sensitivity_mv_per_unit": 2.25}),
                 ("acc_p1_x", {**common, "unit_string": "m/s^2", "points": N}),
                 ("p2_z", {**common, "unit_string": "V", "NI_Sensitivity": 1000.0})]
        objs = [(g, None, {"blow": blow})] + [(f"{g}/'{n}'", a[: N // 2], p) for (n, p), a in zip(names, arrays)]
        first = TOC_META | TOC_NEW_LIST | TOC_RAW | e_flag | (TOC_INTERLEAVED if interleaved_first else 0)
        out += segment(objs, [a[: N // 2] for a in arrays], first)
        out += segment([], [a[N // 2 :] for a in arrays], TOC_RAW | TOC_INTERLEAVED | e_flag)
    with open(path, "wb") as f:
        f.write(out)


def check_with_nptdms(path):
    from nptdms import TdmsFile

    f = TdmsFile.read(path)
    assert f.properties["name"] == "hammer test"
    for blow in (1, 2):
        force, acc1, acc2 = signals(blow)
        g = f[f"blow{blow}"]
        assert np.array_equal(g["force"][:], force), path
        assert np.array_equal(g["acc_p1_x"][:], acc1.astype(np.float32)), path
        assert np.array_equal(g["p2_z"][:], acc2.astype(np.int16)), path
        assert g["force"].properties["sensitivity_mv_per_unit"] == 2.25
        assert g["acc_p1_x"].properties["points"] == N
        assert g.properties["blow"] == blow


for name, big, inter in (("tdms_interleaved.tdms", False, True), ("tdms_big_endian.tdms", True, False)):
    hand_written(os.path.join(out, name), big, inter)
    check_with_nptdms(os.path.join(out, name))
