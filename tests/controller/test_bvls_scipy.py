"""The adapter's bounded least-squares solver (controller/bvls) against the reference,
scipy.optimize.lsq_linear(method='bvls'), on random problems: over- and under-determined,
with solutions inside the box, on its faces and in its corners, and shaped like the
adapter's damped 2x4 Jacobian step."""
import json
import pathlib
import subprocess
import sys

import numpy as np
import pytest
from scipy.optimize import lsq_linear

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))
from conftest import BUILD  # noqa: E402

EXE = str(BUILD / "controller" / "bvls_check")


def problems(rng):
    out = []
    for k in range(400):
        kind = k % 4
        if kind == 0:    # over-determined, general box
            m, n = rng.integers(3, 9), rng.integers(1, 6)
        elif kind == 1:  # under-determined (rank deficient without bounds)
            n = rng.integers(3, 7)
            m = rng.integers(1, n)
        elif kind == 2:  # the adapter's shape: damped 2x4 step (theta0 = K1, K2, F0, L2)
            m, n = 6, 4
        else:            # square
            m = n = rng.integers(1, 6)
        a = rng.normal(size=(m, n))
        if kind == 2:
            a[2:, :] = np.eye(4) * rng.uniform(0.05, 1.0)
        x_true = rng.normal(scale=2.0, size=n)
        b = a @ x_true + rng.normal(scale=0.1, size=m)
        # Boxes that cut through the unconstrained optimum so solutions sit on bounds.
        lo = rng.uniform(-1.5, 0.5, size=n)
        hi = lo + rng.uniform(0.1, 2.0, size=n)
        if k % 10 == 0:
            hi[0] = np.inf  # some one-sided bounds
        out.append((a, b, lo, hi))
    return out


def test_bvls_matches_scipy_on_random_problems():
    rng = np.random.default_rng(1234)
    probs = problems(rng)
    lines = [json.dumps({"a": a.tolist(), "b": b.tolist(), "lo": lo.tolist(),
                         "hi": [None if np.isinf(h) else h for h in hi]}) for a, b, lo, hi in probs]
    r = subprocess.run([EXE], input="\n".join(lines) + "\n", capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    got = [json.loads(x) for x in r.stdout.splitlines()]
    assert len(got) == len(probs)
    on_bounds = 0
    worst = 0.0
    for (a, b, lo, hi), g in zip(probs, got):
        assert g["status"] == "optimal", g
        x = np.array(g["x"])
        ref = lsq_linear(a, b, bounds=(lo, hi), method="bvls", tol=1e-12)
        assert np.all(x >= lo - 1e-12) and np.all(x <= hi + 1e-12)
        # Compare objective values (the minimiser is not unique when A is rank deficient).
        f_ours = float(np.sum((a @ x - b) ** 2))
        f_ref = float(np.sum((a @ ref.x - b) ** 2))
        worst = max(worst, (f_ours - f_ref) / max(1.0, f_ref))
        assert f_ours <= f_ref * (1 + 1e-9) + 1e-10, (g, ref.x)
        if np.linalg.matrix_rank(a) == a.shape[1]:
            assert np.allclose(x, ref.x, atol=1e-7, rtol=1e-7), (x, ref.x)
        on_bounds += int(np.any(np.isclose(x, lo)) or np.any(np.isclose(x, hi)))
    print(f"{len(probs)} problems, {on_bounds} with the solution on a bound; worst relative objective excess {worst:.2e}")
    assert on_bounds > len(probs) // 3
