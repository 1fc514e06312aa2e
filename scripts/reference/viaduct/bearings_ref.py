"""OpenSees reference for the built-in viaduct on bearings (src/viaduct/reference.rs).

A 6-span continuous steel girder (40-50-50-50-50-40 m) on sliding and fixed bearings,
over five columns of 8, 12, 16, 12 and 8 m with pier caps, Rayleigh damping: the same
structure as the spec `SPEC` below states it, built element by element in OpenSeesPy
(3.7.1, from PyPI) as quakedrive's model assumes it (docs/model.md, "Built-in viaduct"):
elastic beam-columns (Euler-Bernoulli: no shear deformation), lumped masses, one
zeroLength spring per bearing direction given, the column bases fixed.

Prints, as Rust constants: the periods of the first 12 modes that move the deck (modes
of a pier alone under a bearing free in that direction move no deck node and are left
out, as quakedrive leaves them out), how many pier-only modes were skipped below the
12th, and the absolute deck accelerations under the closed-form record `ground` at
three deck points, every 0.05 s, from a Newmark (average acceleration) transient at
0.0005 s with Rayleigh damping C = a0 M + a1 K.

    python3 -m venv /tmp/ops && /tmp/ops/bin/pip install openseespy==3.7.1.2 numpy
    # Debian: apt-get install libblas3 liblapack3
    /tmp/ops/bin/python scripts/reference/viaduct/bearings_ref.py > out.txt

Reads nothing; everything is stated here.
"""

import math

import numpy as np
import openseespy.opensees as ops

SPANS = [40.0, 50.0, 50.0, 50.0, 50.0, 40.0]
SPACING = 5.0
DECK = dict(E=2.0e11, G=7.7e10, A=0.9, Iy=1.2, Iz=8.0, J=0.6, m=14000.0, Im=1.5e5)
COLUMN = dict(E=3.0e10, G=1.25e10, A=4.84, Ix=1.95, Iy=1.95, J=3.3, m=12100.0)
CAP = 120000.0
CAP_ROTARY = [1.5e6, 4.0e5, 1.5e6]
ELEMENTS = 4
HEIGHTS = [8.0, 12.0, 16.0, 12.0, 8.0]
SLIDING = dict(k=[None, 1.0e9, 5.0e9], r=[5.0e9, None, None])
FIXED = dict(k=[1.0e9, 1.0e9, 5.0e9], r=[5.0e9, None, None])
ELASTOMERIC = dict(k=[3.0e7, 3.0e7, 5.0e9], r=[5.0e9, None, None])
# Support lines: abutment, P1..P5, abutment.
BEARINGS = [SLIDING, SLIDING, FIXED, ELASTOMERIC, SLIDING, SLIDING, SLIDING]
A0, A1 = 0.2, 0.003
DT_RECORD, DURATION = 0.01, 20.0


def ground(t):
    """The record [m/s^2] X, Y, Z: a few sines under a build-up, hold and decay."""
    env = (t / 3.0) ** 2 if t < 3.0 else (1.0 if t < 8.0 else math.exp(-0.4 * (t - 8.0)))
    tau = 2.0 * math.pi
    x = 1.5 * math.sin(tau * 1.1 * t) + 0.8 * math.sin(tau * 3.7 * t + 0.5)
    y = 2.0 * math.sin(tau * 0.9 * t + 0.3) + 1.0 * math.sin(tau * 2.3 * t) + 0.5 * math.sin(tau * 6.1 * t)
    z = 1.0 * math.sin(tau * 4.3 * t) + 0.5 * math.sin(tau * 8.9 * t + 1.0)
    return env * x, env * y, env * z


def build():
    ops.wipe()
    ops.model("basic", "-ndm", 3, "-ndf", 6)
    xs = [0.0]
    supports = [0]
    for span in SPANS:
        n = max(4, math.ceil(span / SPACING))
        start = xs[-1]
        xs.extend(start + span * k / n for k in range(1, n + 1))
        supports.append(len(xs) - 1)
    deck = list(range(1, len(xs) + 1))
    for tag, x in zip(deck, xs):
        ops.node(tag, x, 0.0, 0.0)
    ops.geomTransf("Linear", 1, 0.0, 0.0, 1.0)  # deck: local z = global Z
    ops.geomTransf("Linear", 2, 1.0, 0.0, 0.0)  # columns: local z = global X
    d = DECK
    mass = {tag: [0.0] * 6 for tag in deck}
    for e, (i, j) in enumerate(zip(deck, deck[1:]), start=1):
        ops.element("elasticBeamColumn", e, i, j, d["A"], d["E"], d["G"], d["J"], d["Iy"], d["Iz"], 1)
        l = xs[j - 1] - xs[i - 1]
        for n in (i, j):
            for k in range(3):
                mass[n][k] += d["m"] * l / 2.0
            mass[n][3] += d["Im"] * l / 2.0
    ele = len(deck)
    node = 1000
    mat = 0
    column_nodes = []
    for s, (line, bearing) in enumerate(zip(supports, BEARINGS)):
        x = xs[line]
        if s == 0 or s == len(supports) - 1:
            top = None  # a rigid base: the bearing's springs go to a fixed node
            node += 1
            base = node
            ops.node(base, x, 0.0, 0.0)
            ops.fix(base, 1, 1, 1, 1, 1, 1)
            other = base
        else:
            h = HEIGHTS[s - 1]
            c = COLUMN
            l = h / ELEMENTS
            chain = []
            for k in range(ELEMENTS + 1):
                node += 1
                ops.node(node, x, 0.0, -h + k * l)
                chain.append(node)
                mass[node] = [0.0] * 6
            ops.fix(chain[0], 1, 1, 1, 1, 1, 1)
            for a, b in zip(chain, chain[1:]):
                ele += 1
                # Iy (about local y = -Y) sways along X; Iz (about local z = X) sways across.
                ops.element("elasticBeamColumn", ele, a, b, c["A"], c["E"], c["G"], c["J"], c["Iy"], c["Ix"], 2)
                for n in (a, b):
                    for k in range(3):
                        mass[n][k] += c["m"] * l / 2.0
            top = chain[-1]
            for k in range(3):
                mass[top][k] += CAP
                mass[top][3 + k] += CAP_ROTARY[k]
            column_nodes.extend(chain[1:])
            other = top
        dirs, mats = [], []
        for k, stiff in enumerate(bearing["k"] + bearing["r"]):
            if stiff is None:
                continue
            mat += 1
            ops.uniaxialMaterial("Elastic", mat, stiff)
            dirs.append(k + 1)
            mats.append(mat)
        ele += 1
        # From the bearing's lower node to the deck; -doRayleigh: zeroLength elements
        # take no Rayleigh damping unless asked, and C = a0 M + a1 K needs all of K.
        ops.element("zeroLength", ele, other, deck[line], "-mat", *mats, "-dir", *dirs, "-doRayleigh", 1)
    for n, m in mass.items():
        ops.mass(n, *m)
    return xs, deck, column_nodes, mass


def deck_share(deck, mass, mode):
    """Share of a mode's kinetic energy (mass-weighted square) on deck translations."""
    total = on_deck = 0.0
    for n, m in mass.items():
        v = ops.nodeEigenvector(n, mode)
        for k in range(6):
            e = m[k] * v[k] ** 2
            total += e
            if n in deck and k < 3:
                on_deck += e
    return on_deck / total


def main():
    xs, deck, column_nodes, mass = build()
    count = 40
    lambdas = ops.eigen("-fullGenLapack", count)
    periods, skipped = [], 0
    for i, lam in enumerate(lambdas, start=1):
        share = deck_share(deck, mass, i)
        if share < 1e-9:
            skipped += 1 if len(periods) < 12 else 0
            continue
        periods.append(2.0 * math.pi / math.sqrt(lam))
        if len(periods) == 12:
            break
    print("/// Periods [s] of the first 12 modes that move the deck (OpenSees, -fullGenLapack).")
    print("pub const PERIODS_S: [f64; 12] = [" + ", ".join(f"{p:.9e}" for p in periods) + "];")
    print(f"/// Pier-only modes below the 12th deck mode.\npub const PIER_ONLY_MODES: usize = {skipped};")

    steps = int(round(DURATION / DT_RECORD))
    samples = [ground(k * DT_RECORD) for k in range(steps + 1)]
    for k, axis in enumerate("XYZ"):
        ops.timeSeries("Path", 10 + k, "-dt", DT_RECORD, "-values", *[s[k] for s in samples])
        ops.pattern("UniformExcitation", 10 + k, k + 1, "-accel", 10 + k)
    ops.rayleigh(A0, A1, 0.0, 0.0)
    ops.constraints("Plain")
    ops.numberer("RCM")
    ops.system("BandGeneral")
    ops.test("NormDispIncr", 1e-12, 10)
    ops.algorithm("Linear")
    dt = 0.0005
    ops.integrator("Newmark", 0.5, 0.25)
    ops.analysis("Transient")
    # Deck points: mid-span of span 1 (20 m), mid-span of span 3 (115 m), over P3 (140 m).
    points = [(xs.index(20.0) + 1, 0), (xs.index(115.0) + 1, 1), (xs.index(115.0) + 1, 2), (xs.index(140.0) + 1, 1)]
    every = int(round(0.05 / dt))
    out = [[] for _ in points]
    t = 0.0
    for step in range(int(round(DURATION / dt)) + 1):
        if step % every == 0:
            g = ground_linear(samples, t)
            for p, (n, k) in enumerate(points):
                out[p].append(ops.nodeAccel(n, k + 1) + g[k])
        ops.analyze(1, dt)
        t = (step + 1) * dt
    print("/// Deck points (chainage [m], axis) of the histories.")
    print("pub const POINTS: [(f64, usize); 4] = [" + ", ".join(f"({xs[n - 1]:.1f}, {k})" for n, k in points) + "];")
    print("/// Absolute accelerations [m/s^2] every 0.05 s from t = 0 (Newmark at 0.0005 s).")
    print(f"pub const HISTORIES: [[f64; {len(out[0])}]; 4] = [")
    for h in out:
        print("    [" + ", ".join(f"{a:.6e}" for a in h) + "],")
    print("];")


def ground_linear(samples, t):
    """The record as OpenSees' Path series reads it: linear between samples."""
    x = t / DT_RECORD
    i = min(int(math.floor(x)), len(samples) - 2)
    f = x - i
    return [samples[i][k] * (1 - f) + samples[i + 1][k] * f for k in range(3)]


if __name__ == "__main__":
    main()
