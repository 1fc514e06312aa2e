"""Reference values for jma.rs and si.rs from pyshindo 0.3.2 (MIT).

pyshindo 0.3.2 declares Python >= 3.12. On 3.12+ it is imported as installed
(`pip install pyshindo==0.3.2`). On 3.11 pass the wheel downloaded with
`pip download pyshindo==0.3.2 --no-deps --python-version 3.12 --only-binary=:all:`:
    python ref/jma_ref.py --wheel pyshindo-0.3.2-py3-none-any.whl
It is unpacked to a temporary directory and its only 3.12-only syntax is rewritten
(`type X = ...` aliases and the PEP 695 `def frozen_mapping[K, V](...)`); no numerical
line is touched. Both routes give the same values (3.11.7 with numpy 2.4.6 and 3.12.1
with numpy 2.5.5 differ in the last bit of one a0).

Prints Rust `const` lines for src/measures/test_support.rs.
"""
import argparse
import re
import sys
import tempfile
import warnings
import zipfile
from pathlib import Path

import numpy as np

from common import read_at2, rust_f64, shared_dir


def import_pyshindo(wheel):
    if sys.version_info >= (3, 12) and wheel is None:
        import pyshindo
        return pyshindo
    if wheel is None:
        raise SystemExit("Python < 3.12: pass --wheel pyshindo-0.3.2-py3-none-any.whl")
    tmp = Path(tempfile.mkdtemp(prefix="pyshindo311_"))
    with zipfile.ZipFile(wheel) as z:
        z.extractall(tmp)
    for py in (tmp / "pyshindo").rglob("*.py"):
        src = py.read_text(encoding="utf-8")
        new = re.sub(r"^type (\w+) = ", r"\1 = ", src, flags=re.M)
        new = new.replace("def frozen_mapping[K, V](values: Mapping[K, V]) -> MappingProxyType[K, V]:",
                          "def frozen_mapping(values):")
        if new != src:
            py.write_text(new, encoding="utf-8")
    sys.path.insert(0, str(tmp))
    import pyshindo
    return pyshindo


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--wheel", default=None)
    args = ap.parse_args()
    warnings.filterwarnings("ignore")
    ps = import_pyshindo(args.wheel)
    from pyshindo.spectrum_intensity import calculate_spectrum_intensity
    from scipy.integrate import trapezoid
    import importlib.metadata as md
    try:
        ver = md.version("pyshindo")
    except md.PackageNotFoundError:
        ver = "0.3.2 (wheel, patched for 3.11)"
    print(f"// python {sys.version.split()[0]}, pyshindo {ver}, numpy {np.__version__}")

    d = shared_dir()
    records = {
        "ELC": ["elcentro-1940/RSN6_IMPVALL.I_I-ELC180.AT2", "elcentro-1940/RSN6_IMPVALL.I_I-ELC270.AT2",
                "elcentro-1940/RSN6_IMPVALL.I_I-ELC-UP.AT2"],
        "KOBE": ["kobe-1995/RSN1106_KOBE_KJM000.AT2", "kobe-1995/RSN1106_KOBE_KJM090.AT2",
                 "kobe-1995/RSN1106_KOBE_KJM-UP.AT2"],
    }
    for key, files in records.items():
        recs = [read_at2(d / f) for f in files]
        dt = recs[0][0]
        n = min(r[1].size for r in recs)
        acc_g = np.stack([r[1][:n] for r in recs], axis=1)
        rate = 1.0 / dt
        r = ps.calculate_measured_intensity(acc_g, rate, unit="g")
        print(f"// {key}: {', '.join(files)}; first {n} samples, dt {dt} s, unit g; "
              f"k = {r.duration_samples}")
        print(rust_f64(f"{key}_JMA_A0_GAL", r.threshold_acceleration_gal))
        print(rust_f64(f"{key}_JMA_RAW", r.intensity_raw))
        print(rust_f64(f"{key}_JMA_REPORTED", r.intensity))
        print(f'pub const {key}_JMA_CLASS: &str = "{r.scale.value}";')

        # SI: horizontals only, with one zero sample prepended (pyshindo seeds the
        # oscillator with v = -a[0] dt; with a[0] = 0 that is the at-rest start).
        h = np.vstack([np.zeros((1, 2)), acc_g[:, :2]])
        si = calculate_spectrum_intensity(h, rate, unit="g", retain_velocity_time_series=True)
        series = si.sv_time_series_cm_s  # (samples, periods, components)
        vec_sv = np.max(np.sqrt(np.sum(series**2, axis=2)), axis=0)
        vec_si = trapezoid(vec_sv, si.periods_s) / 2.4
        print(f"// SI (cm/s), calculate_spectrum_intensity on [0, first {n} samples] of "
              f"{files[0].split('/')[-1]}, {files[1].split('/')[-1]}; vector = max_t |sv_time_series| "
              f"per period, trapezoid / 2.4")
        print(f"pub const {key}_SI_CM_S: [f64; 3] = [{float(si.si_cm_s[0])!r}, {float(si.si_cm_s[1])!r}, {float(vec_si)!r}];")
        # For the record: the effect of pyshindo's start on the unpadded record.
        raw = calculate_spectrum_intensity(acc_g[:, :2], rate, unit="g")
        print(f"//   unpadded record (pyshindo's own start): {float(raw.si_cm_s[0])!r}, {float(raw.si_cm_s[1])!r}")

    # Sine sanity check of the analytic test in jma.rs: 1 Hz, 50 gal, one axis, 10 s at 100 Hz.
    t = np.arange(1000) / 100.0
    acc = np.zeros((1000, 3))
    acc[:, 1] = 50.0 * np.sin(2 * np.pi * t)
    r = ps.calculate_measured_intensity(acc, 100.0, unit="gal")
    print(f"// sine check: a0 = {r.threshold_acceleration_gal!r} gal, I = {r.intensity_raw!r}")


if __name__ == "__main__":
    main()
