"""Reference values for peaks.rs, arias.rs and spectra.rs.

Packages: eqsig 1.2.17, pyrotd 0.6.1, numpy, scipy (versions printed in the output).
Run:  python ref/measures_ref.py > ref/measures_ref.out
It prints Rust `const` lines that are pasted into src/measures/test_support.rs.
Works on Python 3.11 and 3.12 (pyrotd needs setuptools < 81 for pkg_resources).
"""
import math
import sys
import warnings

import numpy as np
import scipy
from scipy.integrate import cumulative_trapezoid

warnings.filterwarnings("ignore")
import eqsig  # noqa: E402
import eqsig.im  # noqa: E402
import eqsig.sdof  # noqa: E402
import pyrotd  # noqa: E402

from common import G, read_two_column, rust_array, rust_f64, shared_dir, synthetic_record  # noqa: E402

EQSIG_TWO_PI = 6.2831853  # eqsig.sdof.nigam_and_jennings_response uses this for 2*pi


def substeps(period, dt):
    """spectra.rs `substeps`: m = ceil(40 dt / T), clamped to 1..64."""
    m = math.ceil(40.0 * dt / period * (1.0 - 1e-12))
    return min(max(m, 1), 64)


def refine(acc, m):
    """The record linearly interpolated to m sub-steps per interval, with the same
    arithmetic as spectra.rs (a0 + (a1 - a0) * (j/m), exact ends)."""
    if m == 1:
        return np.asarray(acc, dtype=float)
    a0, a1 = acc[:-1], acc[1:]
    cols = [a0] + [a0 + (a1 - a0) * (j * (1.0 / m)) for j in range(1, m)]
    fine = np.stack(cols, axis=1).reshape(-1)
    return np.append(fine, acc[-1])


def nj_spectrum(acc_m_s2, dt, periods, xi):
    """SD, PSA, SV, SA from eqsig's Nigam-Jennings response series, on the record refined
    to the same sub-steps as spectra.rs, period by period.

    eqsig computes w = 6.2831853 / T; passing T' = T * 6.2831853 / (2 pi) makes its w
    equal 2 pi / T, so the comparison tests the recursion, not the constant.
    """
    out = []
    for t in np.asarray(periods, dtype=float):
        m = substeps(t, dt)
        u, v, a = eqsig.sdof.response_series(refine(acc_m_s2, m), dt / m,
                                             np.array([t * EQSIG_TWO_PI / (2.0 * np.pi)]), xi)
        w = 2.0 * np.pi / t
        sd = np.max(np.abs(u))
        out.append((sd, w * w * sd, np.max(np.abs(v)), np.max(np.abs(a))))
    return [np.array(c) for c in zip(*out)]


def baseline_poly(acc, dt, order):
    """The documented procedure of peaks.rs, written with numpy.polyfit (weights =
    sqrt of the trapezoid weights, since polyfit weights the unsquared residual)."""
    v = cumulative_trapezoid(acc, dx=dt, initial=0)
    if order is not None:
        n = v.size
        x = np.linspace(-1.0, 1.0, n)
        wts = np.ones(n)
        wts[0] = wts[-1] = 0.5
        coef = np.polyfit(x, v, order, w=np.sqrt(wts))
        v = v - np.polyval(coef, x)
    d = cumulative_trapezoid(v, dx=dt, initial=0)
    return np.max(np.abs(v)), np.max(np.abs(d))


def interp_d5_95(acc, dt):
    h = cumulative_trapezoid(acc**2, dx=dt, initial=0)
    total = h[-1]

    def cross(level):
        i = int(np.searchsorted(h, level, side="left"))
        if i == 0:
            return 0.0
        return (i - 1 + (level - h[i - 1]) / (h[i] - h[i - 1])) * dt

    return cross(0.95 * total) - cross(0.05 * total)


def main():
    print(f"// python {sys.version.split()[0]}, eqsig {eqsig.__version__}, pyrotd {pyrotd.__version__}, "
          f"numpy {np.__version__}, scipy {scipy.__version__}")
    out = []

    # --- synthetic record, spectra --------------------------------------------------
    dt = 0.01
    syn = synthetic_record(3000, dt, 0)
    periods = np.geomspace(0.02, 10.0, 15)
    sd, psa, sv, sa = nj_spectrum(syn, dt, periods, 0.05)
    out.append("// synthetic_record(3000, 0.01, 0), 5 % damping, eqsig.sdof.response_series")
    out += [rust_array("SYN_PERIODS_S", periods), rust_array("SYN_SD_M", sd),
            rust_array("SYN_PSA_M_S2", psa), rust_array("SYN_SV_M_S", sv), rust_array("SYN_SA_M_S2", sa)]

    # --- El Centro NS (elcentro.txt) -----------------------------------------------
    acc = read_two_column(shared_dir() / "elcentro-1940/elcentro.txt") * G
    dt = 0.02
    i_pga = int(np.argmax(np.abs(acc)))
    out.append("// El Centro NS, elcentro.txt (1560 samples, dt 0.02 s, g -> m/s2 with 9.80665)")
    out.append(rust_f64("ELC_PGA_M_S2", np.abs(acc[i_pga])))
    out.append(rust_f64("ELC_PGA_TIME_S", i_pga * dt))
    asig = eqsig.AccSignal(acc, dt)
    pgv_none = np.max(np.abs(asig.velocity))
    pgd_none = np.max(np.abs(asig.displacement))
    # eqsig's uncorrected integration must equal our own numpy version of it
    assert np.isclose(pgv_none, baseline_poly(acc, dt, None)[0], rtol=1e-14)
    out.append("// eqsig AccSignal.velocity / .displacement (cumulative trapezoid, no correction)")
    out += [rust_f64("ELC_PGV_NONE", pgv_none), rust_f64("ELC_PGD_NONE", pgd_none)]
    out.append("// numpy.polyfit of the velocity, degree 1 and 2, trapezoid weights (peaks.rs docs)")
    for order in (1, 2):
        v, d = baseline_poly(acc, dt, order)
        out += [rust_f64(f"ELC_PGV_P{order}", v), rust_f64(f"ELC_PGD_P{order}", d)]
    ia = eqsig.im.calc_arias_intensity(asig)[-1]
    out.append("// eqsig.im.calc_arias_intensity (g = 9.81), calc_sig_dur, calc_brac_dur(0.05 g)")
    out.append(rust_f64("ELC_ARIAS_EQSIG_G981", ia))
    out.append(rust_f64("ELC_D5_95_EQSIG", eqsig.im.calc_sig_dur(asig)))
    out.append(rust_f64("ELC_BRACKETED_EQSIG", eqsig.im.calc_brac_dur(asig, 0.05 * G)))
    out.append("// D5-95 with crossings interpolated between samples (numpy, arias.rs docs)")
    out.append(rust_f64("ELC_D5_95_INTERP", interp_d5_95(acc, dt)))

    periods = np.geomspace(0.02, 10.0, 20)
    sd, psa, sv, sa = nj_spectrum(acc, dt, periods, 0.05)
    out.append("// 5 % damping, eqsig.sdof.response_series")
    out += [rust_array("ELC_PERIODS_S", periods), rust_array("ELC_SD_M", sd),
            rust_array("ELC_PSA_M_S2", psa), rust_array("ELC_SV_M_S", sv), rust_array("ELC_SA_M_S2", sa)]
    # pyrotd: frequency-domain oscillator, an independent algorithm. It treats its input
    # as band-limited, so it is given the record linearly interpolated to dt/20 (the
    # piecewise-linear signal N&J integrates, up to aliasing far above 25 Hz), zero-padded
    # to 4x (even length) so that its circular convolution does not wrap long periods.
    fine = refine(acc, 20)
    n_pad = 4 * fine.size + (4 * fine.size) % 2
    acc_g = np.zeros(n_pad)
    acc_g[: fine.size] = fine / G
    pyrotd.processes = 1
    rec = pyrotd.calc_spec_accels(dt / 20, acc_g, 1.0 / periods, 0.05)
    psa_rotd = np.asarray(rec.spec_accel) * G
    out.append("// pyrotd.calc_spec_accels on the record linearly interpolated to dt/20, zero-padded to 4x")
    out.append(rust_array("ELC_PSA_PYROTD_M_S2", psa_rotd))
    rel = np.abs(psa_rotd / psa - 1.0)
    print("// pyrotd vs sub-stepped N&J PSA, relative difference per period:")
    print("//   " + " ".join(f"{t:.3g}:{r:.1e}" for t, r in zip(periods, rel)))
    print(f"//   max {rel.max():.2e}")
    plain = [eqsig.sdof.pseudo_response_spectra(acc, dt, np.array([t * EQSIG_TWO_PI / (2 * np.pi)]), 0.05)[0][0]
             for t in periods]
    print("// for information: sample-only SD (no sub-steps) / sub-stepped SD - 1:")
    print("//   " + " ".join(f"{t:.3g}:{p / s - 1:.1e}" for t, p, s in zip(periods, plain, sd)))
    print("\n".join(out))


if __name__ == "__main__":
    main()
