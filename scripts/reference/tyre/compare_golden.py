from mf52_ref import CAR, fx0, fy0_parts, mz0
from golden_teasit_car import FX, FY
worst = 0
for fz, k, g in FX:
    v = fx0(CAR, fz, k)
    e = abs(v - g) / max(abs(g), 1e-9) if g else abs(v)
    worst = max(worst, e if g else 0)
    print(f"Fx fz={fz} k={k:+.3f} ref={v:12.4f} golden={g:12.4f} rel={e:.2e}")
print("worst Fx rel", worst)
for use_tan in (False, True):
    for dc in (False, True):
        wf = wm = 0
        for fz, a, gfy, gmz in FY:
            fy = fy0_parts(CAR, fz, a, use_tan)[0]
            mz, _ = mz0(CAR, fz, a, use_tan, dc)
            ef = abs(fy - gfy) / abs(gfy)
            em = abs(mz - gmz) / abs(gmz)
            if abs(a) >= 0.0105:
                wf = max(wf, ef)
            wm = max(wm, em)
        print(f"tan={use_tan} double_cos={dc}: worst Fy rel {wf:.3e}, worst Mz rel {wm:.3e}")
