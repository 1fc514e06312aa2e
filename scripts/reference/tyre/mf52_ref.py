"""Throw-away, independent transcription of the MF 5.2 / PAC2002 pure-slip equations
(Pacejka 2012, eqs 4.E1-4.E47 at zero camber, all lambdas 1), written in plain Python
math to cross-check the Rust implementation in ../src/sim/tyre.rs.

Conventions chosen to match the Rust file:
  * alpha* = tan(alpha)  (4.E3, Vcx > 0)
  * E sign switch uses the *shifted* slip (kappa_x, alpha_y), E capped at 1 (as MFeval)
  * cos'(alpha) = cos(alpha) appears once in t and once in Mzr (MF 5.2 manual; the
    2012 book additionally has cos(alpha) inside Dr -- toggle with DOUBLE_COS).
"""
import math

CAR = dict(FNOMIN=4000.0, R0=0.313,
    PCX1=1.685, PDX1=1.210, PDX2=-0.037, PDX3=0.0, PEX1=0.344, PEX2=0.095, PEX3=-0.020, PEX4=0.0,
    PKX1=21.51, PKX2=-0.163, PKX3=0.245, PHX1=-0.002, PHX2=0.002, PVX1=0.0, PVX2=0.0,
    PCY1=1.193, PDY1=-0.990, PDY2=0.145, PEY1=-1.003, PEY2=-0.537, PEY3=-0.083,
    PKY1=-14.95, PKY2=2.130, PHY1=0.003, PHY2=-0.001, PVY1=0.045, PVY2=-0.024,
    QBZ1=8.964, QBZ2=-1.106, QBZ3=-0.842, QBZ9=18.47, QBZ10=0.0, QCZ1=1.180,
    QDZ1=0.100, QDZ2=-0.001, QDZ6=-0.008, QDZ7=0.000,
    QEZ1=-1.609, QEZ2=-0.359, QEZ3=0.0, QEZ4=0.174, QHZ1=0.007, QHZ2=-0.002)

TRUCK = dict(FNOMIN=35000.0, R0=0.548,
    PCX1=1.7204, PDX1=0.77751, PDX2=-0.24431, PDX3=-0.00015908, PEX1=0.46659, PEX2=0.393,
    PEX3=0.076024, PEX4=2.6509e-06, PKX1=14.848, PKX2=-9.8161, PKX3=0.15818,
    PHX1=-0.00088873, PHX2=-0.00067818, PVX1=-5.5714e-07, PVX2=6.2972e-06,
    PCY1=1.5874, PDY1=0.73957, PDY2=-0.075004, PEY1=0.37562, PEY2=-0.069325, PEY3=0.29168,
    PKY1=-10.289, PKY2=3.3343, PHY1=0.0056509, PHY2=-0.0020257, PVY1=0.015216, PVY2=-0.010365,
    QBZ1=5.8978, QBZ2=-0.1535, QBZ3=-2.0052, QBZ9=10.637, QBZ10=0.0, QCZ1=1.4982,
    QDZ1=0.085549, QDZ2=-0.025298, QDZ6=-0.0013373, QDZ7=0.0013869,
    QEZ1=-0.0084519, QEZ2=0.0097389, QEZ3=0.0, QEZ4=4.3583, QHZ1=0.0085657, QHZ2=-0.0042922)


def sgn(x):
    return 1.0 if x >= 0.0 else -1.0


def fx0(p, fz, kappa):
    fz0 = p["FNOMIN"]
    dfz = (fz - fz0) / fz0
    cx = p["PCX1"]
    mux = p["PDX1"] + p["PDX2"] * dfz
    dx = mux * fz
    kx = fz * (p["PKX1"] + p["PKX2"] * dfz) * math.exp(p["PKX3"] * dfz)
    bx = kx / (cx * dx)
    shx = p["PHX1"] + p["PHX2"] * dfz
    svx = fz * (p["PVX1"] + p["PVX2"] * dfz)
    kx_ = kappa + shx
    ex = (p["PEX1"] + p["PEX2"] * dfz + p["PEX3"] * dfz * dfz) * (1.0 - p["PEX4"] * sgn(kx_))
    ex = min(ex, 1.0)
    return dx * math.sin(cx * math.atan(bx * kx_ - ex * (bx * kx_ - math.atan(bx * kx_)))) + svx


def fy0_parts(p, fz, alpha, use_tan=True):
    fz0 = p["FNOMIN"]
    dfz = (fz - fz0) / fz0
    a = math.tan(alpha) if use_tan else alpha
    cy = p["PCY1"]
    muy = p["PDY1"] + p["PDY2"] * dfz
    dy = muy * fz
    ky = p["PKY1"] * fz0 * math.sin(2.0 * math.atan(fz / (p["PKY2"] * fz0)))
    by = ky / (cy * dy)
    shy = p["PHY1"] + p["PHY2"] * dfz
    svy = fz * (p["PVY1"] + p["PVY2"] * dfz)
    ay = a + shy
    ey = min((p["PEY1"] + p["PEY2"] * dfz) * (1.0 - p["PEY3"] * sgn(ay)), 1.0)
    fy = dy * math.sin(cy * math.atan(by * ay - ey * (by * ay - math.atan(by * ay)))) + svy
    return fy, dict(dfz=dfz, a=a, by=by, cy=cy, ky=ky, shy=shy, svy=svy)


def mz0(p, fz, alpha, use_tan=True, double_cos=False):
    fy, q = fy0_parts(p, fz, alpha, use_tan)
    dfz, a = q["dfz"], q["a"]
    fz0, r0 = p["FNOMIN"], p["R0"]
    cosa = math.cos(alpha)
    sht = p["QHZ1"] + p["QHZ2"] * dfz
    at = a + sht
    shf = q["shy"] + q["svy"] / q["ky"]
    ar = a + shf
    bt = p["QBZ1"] + p["QBZ2"] * dfz + p["QBZ3"] * dfz * dfz
    ct = p["QCZ1"]
    dt = fz * (r0 / fz0) * (p["QDZ1"] + p["QDZ2"] * dfz)
    et = (p["QEZ1"] + p["QEZ2"] * dfz + p["QEZ3"] * dfz * dfz) * (
        1.0 + p["QEZ4"] * (2.0 / math.pi) * math.atan(bt * ct * at))
    et = min(et, 1.0)
    t = dt * math.cos(ct * math.atan(bt * at - et * (bt * at - math.atan(bt * at)))) * cosa
    br = p["QBZ9"] + p["QBZ10"] * q["by"] * q["cy"]
    dr = fz * r0 * (p["QDZ6"] + p["QDZ7"] * dfz)
    if double_cos:
        dr *= cosa
    mzr = dr * math.cos(math.atan(br * ar)) * cosa
    return -t * fy + mzr, fy
