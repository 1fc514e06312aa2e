"""Reference values for the truck 315/80R22.5 set (no published golden data exists in reach):
evaluated with mf52_ref.py, the independent Python transcription that reproduces the teasit
oracle for the car set (see compare_golden.py). Prints Rust tuples for the test table."""
from mf52_ref import TRUCK, fx0, fy0_parts, mz0
print("// (fz, kappa, fx)")
for fz in (17500.0, 35000.0, 52500.0, 70000.0):
    for k in (-0.5, -0.1, -0.02, 0.01, 0.05, 0.15, 0.5):
        print(f"({fz:.1f}, {k}, {fx0(TRUCK, fz, k)!r}),")
print("// (fz, alpha, fy, mz)")
for fz in (17500.0, 35000.0, 52500.0, 70000.0):
    for a in (-0.3, -0.08, -0.02, 0.005, 0.03, 0.1, 0.3):
        mz, fy = mz0(TRUCK, fz, a, use_tan=True, double_cos=True)
        print(f"({fz:.1f}, {a}, {fy!r}, {mz!r}),")
