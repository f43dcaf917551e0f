"""SciPy peer of `failmode gev fit` (maximum likelihood).

Writes synthetic block-maxima data sets (drawn with NumPy from
scipy.stats.genextreme) to tests/fixtures/scipy/data_*.csv, fits each with
scipy.stats.genextreme.fit, polishes the fit with a tight Nelder-Mead on the
same negative log-likelihood (genextreme.fit's own tolerances are loose), and
writes tests/fixtures/scipy/mle.json. SciPy's shape is c = -xi (Coles'
convention, used by failmode); the JSON gives both.

Usage:  PY=$(bash benches/peers/scipy/setup.sh); $PY benches/peers/scipy/genextreme_mle.py
"""

import json
import os
import sys

import numpy as np
import scipy
from scipy import optimize, stats

HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "..", "..", "..", "tests", "fixtures", "scipy")

# (name, xi (Coles), mu, sigma, n, seed)
CASES = [
    ("bounded_n50", -0.3, 1.0, 0.5, 50, 1),
    ("gumbel_n50", 0.0, 1.0, 0.5, 50, 2),
    ("heavy_n50", 0.3, 1.0, 0.5, 50, 3),
    ("bounded_n1000", -0.3, 1.0, 0.5, 1000, 4),
    ("gumbel_n1000", 0.0, 1.0, 0.5, 1000, 5),
    ("heavy_n1000", 0.3, 1.0, 0.5, 1000, 6),
    ("scaled_n300", 0.1, 250.0, 12.0, 300, 7),
]


def nll(params, x):
    c, loc, log_scale = params
    v = stats.genextreme.logpdf(x, c, loc=loc, scale=np.exp(log_scale))
    s = np.sum(v)
    return -s if np.isfinite(s) else np.inf


def main():
    os.makedirs(OUT, exist_ok=True)
    results = {
        "scipy_version": scipy.__version__,
        "numpy_version": np.__version__,
        "python": sys.version.split()[0],
        "convention": "xi = -c (scipy.stats.genextreme shape c)",
        "cases": {},
    }
    for name, xi, mu, sigma, n, seed in CASES:
        rng = np.random.default_rng(seed)
        x = stats.genextreme.rvs(-xi, loc=mu, scale=sigma, size=n, random_state=rng)
        path = os.path.join(OUT, f"data_{name}.csv")
        with open(path, "w") as f:
            f.write("maximum\n")
            for v in x:
                f.write(repr(float(v)) + "\n")
        c0, loc0, scale0 = stats.genextreme.fit(x)
        res = optimize.minimize(
            nll,
            [c0, loc0, np.log(scale0)],
            args=(x,),
            method="Nelder-Mead",
            options={"xatol": 1e-10, "fatol": 1e-12, "maxiter": 20000, "maxfev": 40000},
        )
        c, loc, log_scale = res.x
        results["cases"][name] = {
            "data": f"data_{name}.csv",
            "truth": {"mu": mu, "sigma": sigma, "xi": xi},
            "n": n,
            "fit": {"c": c0, "loc": loc0, "scale": scale0, "xi": -c0,
                    "loglik": -nll([c0, loc0, np.log(scale0)], x)},
            "polished": {"c": c, "loc": loc, "scale": float(np.exp(log_scale)), "xi": -c,
                         "loglik": -res.fun, "converged": bool(res.success)},
        }
        print(f"{name}: xi {-c:.6f} mu {loc:.6f} sigma {np.exp(log_scale):.6f} loglik {-res.fun:.6f}")
    with open(os.path.join(OUT, "mle.json"), "w") as f:
        json.dump(results, f, indent=2, sort_keys=True)
        f.write("\n")


if __name__ == "__main__":
    main()
