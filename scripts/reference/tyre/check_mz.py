"""Book-convention Mz (tan(alpha) throughout, cos twice) against the teasit Mz0 golden rows."""
import math
from mf52_ref import CAR, fy0_parts, mz0
from golden_teasit_car import FY
peak = {}
for fz, a, gfy, gmz in FY:
    peak[fz] = max(peak.get(fz, 0), abs(gmz))
for fz, a, gfy, gmz in FY:
    m_book, _ = mz0(CAR, fz, a, True, True)
    print(f"fz={fz} a={a:+.4f} golden={gmz:10.4f} book={m_book:10.4f} diff/peak={(m_book-gmz)/peak[fz]:+.2e} rel={(m_book-gmz)/gmz:+.2e}")
