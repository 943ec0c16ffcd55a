#!/usr/bin/env python3
"""Reference fits for test_interpolation: SciPy's make_interp_spline on given params and knots,
and the parameters of the data points computed here, independently of the library, with numpy.

Usage: scipy_interp.py IN.json OUT.json
IN:  {"cases": [{"params": [...], "knots": [...], "points": [[x,y,z],...], "degree": 3,
                 "parametrization": "chord" | "centripetal" | "uniform",
                 "d0": [dx,dy,dz] | null, "d1": [...] | null}, ...]}
OUT: {"scipy": "<version>", "cases": [{"control_points": [[x,y,z],...], "params": [...]}, ...]}
"params" are the points' own: chord length (cumulative |P_i - P_{i-1}| over the total),
centripetal (the same of |P_i - P_{i-1}|^(1/2), Lee 1989) or uniform (i / (n - 1)), on [0, 1].
Exits non-zero (with a message) if SciPy is missing: the comparison must not pass silently.
"""
import json
import sys

try:
    import numpy as np
    import scipy
    from scipy.interpolate import make_interp_spline
except ImportError as e:  # pragma: no cover
    sys.stderr.write(f"scipy_interp.py: SciPy is required ({e})\n")
    sys.exit(3)


def parameters(points, method):
    """The data points' parameters on [0, 1] (numpy, from the points alone)."""
    gaps = np.linalg.norm(np.diff(points, axis=0), axis=1)
    if method == "chord":
        steps = gaps
    elif method == "centripetal":
        steps = np.sqrt(gaps)
    elif method == "uniform":
        steps = np.ones_like(gaps)
    else:
        raise SystemExit(f"scipy_interp.py: unknown parametrization {method!r}")
    u = np.concatenate(([0.0], np.cumsum(steps)))
    return u / u[-1]


def main():
    with open(sys.argv[1]) as f:
        spec = json.load(f)
    out = []
    for case in spec["cases"]:
        x = np.asarray(case["params"], dtype=float)
        y = np.asarray(case["points"], dtype=float)
        t = np.asarray(case["knots"], dtype=float)
        k = int(case["degree"])
        bc = None
        if case.get("d0") is not None or case.get("d1") is not None:
            left = [(1, np.asarray(case["d0"], dtype=float))] if case.get("d0") is not None else None
            right = [(1, np.asarray(case["d1"], dtype=float))] if case.get("d1") is not None else None
            bc = (left, right)
        spl = make_interp_spline(x, y, k=k, t=t, bc_type=bc)
        out.append({"control_points": spl.c.tolist(),
                    "params": parameters(y, case["parametrization"]).tolist()})
    with open(sys.argv[2], "w") as f:
        json.dump({"scipy": scipy.__version__, "cases": out}, f)


if __name__ == "__main__":
    main()
