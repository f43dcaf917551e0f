#!/usr/bin/env python3
"""PYPOWER peer of `failmode powerflow`: AC power flow (Newton-Raphson, flat start
as in MATPOWER's runpf with the case's own set-points, reactive limits not enforced)
of the MATPOWER .m case files in data/power/, one JSON fixture per case.

PYPOWER reads .py/.mat cases, not .m files, so this script reads the .m matrices
itself (regexes over `mpc.NAME = [ ... ];`, `%` comments, `;` or newline row ends)
and hands them to pypower.runpf unchanged.

    PY=$(bash benches/peers/pypower/setup.sh)
    $PY benches/peers/pypower/pypower_flow.py --out tests/fixtures/pypower
"""

import argparse
import json
import os
import re

import numpy as np
import pypower
from pypower.api import ppoption, runpf

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "..")
CASES = ["case14", "case30", "case_ieee30", "case57", "case118"]


def read_m(path):
    text = open(path).read()
    base = float(re.search(r"mpc\.baseMVA\s*=\s*([-+0-9.eE]+)\s*;", text).group(1))

    def matrix(name):
        body = re.search(r"mpc\." + name + r"\s*=\s*\[(.*?)\]\s*;", text, re.S).group(1)
        rows = []
        for line in body.splitlines():
            line = line.split("%", 1)[0]
            for chunk in line.split(";"):
                vals = chunk.replace(",", " ").split()
                if vals:
                    rows.append([float(v) for v in vals])
        return np.array(rows, dtype=float)

    return {"version": "2", "baseMVA": base, "bus": matrix("bus"), "gen": matrix("gen"),
            "branch": matrix("branch"), "gencost": matrix("gencost")}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", required=True)
    ap.add_argument("--data", default=os.path.join(ROOT, "data", "power"))
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    opt = ppoption(PF_ALG=1, PF_TOL=1e-12, PF_MAX_IT=20, ENFORCE_Q_LIMS=0, VERBOSE=0, OUT_ALL=0)
    for name in CASES:
        ppc = read_m(os.path.join(args.data, name + ".m"))
        res, ok = runpf(ppc, opt)
        assert ok, name
        bus, gen, br = res["bus"], res["gen"], res["branch"]
        out = {
            "case": name,
            "solver": f"PYPOWER {pypower.__version__ if hasattr(pypower, '__version__') else '5.1.16'} runpf (Newton, PF_TOL=1e-12)",
            "bus_vm": bus[:, 7].tolist(),
            "bus_va_deg": bus[:, 8].tolist(),
            "gen_pg": gen[:, 1].tolist(),
            "gen_qg": gen[:, 2].tolist(),
            "branch_pf": br[:, 13].tolist(),
            "branch_qf": br[:, 14].tolist(),
            "branch_pt": br[:, 15].tolist(),
            "branch_qt": br[:, 16].tolist(),
        }
        with open(os.path.join(args.out, name + ".json"), "w") as f:
            json.dump(out, f, indent=1)
            f.write("\n")
        print(name, "ok", "Vm range", bus[:, 7].min(), bus[:, 7].max())


if __name__ == "__main__":
    main()
