"""Writes UFF test fixtures with pyuff (an independent implementation) for
stages/modal/tests/uff_pyuff.rs. Deterministic formulas, no randomness:
the Rust test recomputes the same values and compares.

    pip install pyuff==2.5.8
    python3 bench/modal/make_uff_fixtures.py stages/modal/tests/data
"""
import os
import sys

import numpy as np
import pyuff

out = sys.argv[1] if len(sys.argv) > 1 else "stages/modal/tests/data"
os.makedirs(out, exist_ok=True)

N = 64
DF = 0.5
f = np.arange(N) * DF


def frf(node):
    """Accelerance of one mode at 10 Hz, 2 % damping, residue scaled by node."""
    w = 2 * np.pi * f
    wn = 2 * np.pi * 10.0
    return -(w ** 2) * (0.1 * node) / (wn ** 2 - w ** 2 + 2j * 0.02 * wn * w)


def frf_dataset(node, binary):
    return pyuff.prepare_58(
        binary=binary,
        id1="spindle fixture",
        id2=f"frf node {node}",
        func_type=4,
        rsp_node=node,
        rsp_dir=3,
        ref_node=1,
        ref_dir=3,
        abscissa_spacing=1,
        abscissa_spec_data_type=18,
        ordinate_spec_data_type=12,
        orddenom_spec_data_type=13,
        data=frf(node),
        x=f,
    )


for binary, name in [(0, "pyuff_frf_ascii.uff"), (1, "pyuff_frf_binary.uff")]:
    path = os.path.join(out, name)
    if os.path.exists(path):
        os.remove(path)
    # pyuff 2.5.8 truncates the file when it switches to binary in "overwrite"
    # mode, so start from an empty file and append every set.
    open(path, "w").close()
    pyuff.UFF(path).write_sets([frf_dataset(n, binary) for n in (2, 3)], mode="add")

FS = 256.0
T = np.arange(128) / FS
force = np.where(T < 0.02, 100.0 * np.sin(np.pi * T / 0.02), 0.0)
acc = np.exp(-3.0 * T) * np.sin(2 * np.pi * 12.0 * T)
sets = [
    pyuff.prepare_58(id1="force", func_type=1, rsp_node=1, rsp_dir=3, ref_node=1, ref_dir=3,
                     abscissa_spacing=1, abscissa_spec_data_type=17, ordinate_spec_data_type=13,
                     orddenom_spec_data_type=0, ordinate_axis_units_lab="N", data=force, x=T),
    pyuff.prepare_58(id1="acc", func_type=1, rsp_node=2, rsp_dir=-1, ref_node=1, ref_dir=3,
                     abscissa_spacing=1, abscissa_spec_data_type=17, ordinate_spec_data_type=12,
                     orddenom_spec_data_type=0, ordinate_axis_units_lab="m/s^2", data=acc, x=T),
]
path = os.path.join(out, "pyuff_time_ascii.uff")
if os.path.exists(path):
    os.remove(path)
pyuff.UFF(path).write_sets(sets, mode="overwrite")

# Dataset 55: two complex modes at nodes 1..3.
modes = []
for r, lam in enumerate([complex(-1.5, 62.8), complex(-4.0, 150.0)]):
    nodes = np.array([1, 2, 3])
    shape = lambda k: np.array([complex(0.1 * (n + k + r), -0.05 * n) for n in nodes])
    modes.append(pyuff.prepare_55(id1="spindle fixture", id2=f"mode {r + 1}", id3="NONE", id4="NONE", id5="NONE",
                                  model_type=1, analysis_type=3, data_ch=2, spec_data_type=8, load_case=1,
                                  mode_n=r + 1, eig=lam, modal_a=0j, modal_b=0j,
                                  node_nums=nodes, r1=shape(0), r2=shape(1), r3=shape(2)))
path = os.path.join(out, "pyuff_modes55.uff")
if os.path.exists(path):
    os.remove(path)
pyuff.UFF(path).write_sets(modes, mode="overwrite")
print("wrote fixtures to", out)
