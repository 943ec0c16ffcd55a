#!/usr/bin/env python3
"""The coefficients of include/scrubplan/frames/detail/atan2.hpp's kernel.

atan w = w + w·z·Q(z), z = w², for |w| ≤ 1/2: Q is the Chebyshev fit (mpmath.chebyfit, 50
digits) of g(z) = (atan √z − √z) / z^{3/2} on [0, 1/4], degree 12. Prints the coefficients
(constant term first) and the fit's error. Needs python3-mpmath (Debian).
"""
import mpmath as mp

mp.mp.dps = 50
DEGREE = 12
END = mp.mpf(1) / 4


def g(z):
    if z == 0:
        return mp.mpf(-1) / 3
    w = mp.sqrt(z)
    return (mp.atan(w) - w) / (w * z)


poly, err = mp.chebyfit(g, [0, END], DEGREE + 1, error=True)
print(f"// degree {DEGREE} on [0, 1/4]: max |Q - g| = {mp.nstr(err, 3)}, "
      f"relative in atan: {mp.nstr(err * END, 3)}")
for i, c in enumerate(reversed(poly)):  # chebyfit lists the highest degree first
    print(f"c{i} = {mp.nstr(c, 20)},")
