"""Shared helpers of the reference scripts: record readers and the synthetic record.

The synthetic record must stay identical to `synthetic_record` in
src/measures/test_support.rs.
"""
import math
import os
from pathlib import Path

import numpy as np

G = 9.80665  # m/s^2, as in the Rust crate


def shared_dir() -> Path:
    here = Path(__file__).resolve().parent
    for cand in (
        os.environ.get("GROUND_MOTIONS_DIR"),
        # scripts/reference/measures/ in the repository, shared/ beside the repository
        here.parents[3] / "shared/data/ground-motions",
    ):
        if cand and Path(cand).is_dir():
            return Path(cand)
    raise SystemExit("ground-motions directory not found; set GROUND_MOTIONS_DIR")


def read_at2(path):
    """PEER AT2: 4 header lines, NPTS and DT on line 4 (several spellings), values in g."""
    lines = Path(path).read_text().splitlines()
    hdr = lines[3].upper()
    if "NPTS=" in hdr.replace(" ", ""):
        h = hdr.replace(" ", "")
        npts = int(h.split("NPTS=")[1].split(",")[0])
        dt = float(h.split("DT=")[1].split("SEC")[0].rstrip(","))
    else:  # "4096    0.0100    NPTS, DT"
        parts = hdr.split()
        npts, dt = int(parts[0]), float(parts[1])
    vals = np.array([float(v) for line in lines[4:] for v in line.split()])
    assert vals.size >= npts, (path, vals.size, npts)
    return dt, vals[:npts]


def read_two_column(path):
    """elcentro.txt: time [s], accel [g]."""
    data = np.loadtxt(path)
    return data[:, 1]


def synthetic_record(n, dt, seed):
    """Five sines under a build-up / strong / decay envelope (m/s^2)."""
    freqs = [0.3, 0.8, 1.7, 3.1, 6.3]
    amps = [0.5, 1.0, 1.2, 0.8, 0.4]
    out = np.empty(n)
    for i in range(n):
        t = i * dt
        if t < 2.0:
            env = (t / 2.0) ** 2
        elif t < 10.0:
            env = 1.0
        else:
            env = math.exp(-0.5 * (t - 10.0))
        s = 0.0
        for k in range(5):
            s += amps[k] * math.sin(2.0 * math.pi * freqs[k] * (1.0 + 0.1 * seed) * t + 0.7 * k + seed)
        out[i] = env * s
    return out


def rust_array(name, values, unit_comment=""):
    vals = ", ".join(repr(float(v)) for v in values)
    c = f" // {unit_comment}" if unit_comment else ""
    return f"pub const {name}: [f64; {len(values)}] = [{vals}];{c}"


def rust_f64(name, value, unit_comment=""):
    c = f" // {unit_comment}" if unit_comment else ""
    return f"pub const {name}: f64 = {float(value)!r};{c}"
