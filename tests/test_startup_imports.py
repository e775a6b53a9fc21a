"""What a Monte Carlo command imports (start-up is part of its time target).

``flexjoint montecarlo`` without ``--out`` draws no figure: no matplotlib; its kernels call
no scipy: no ``scipy.integrate`` and no ``scipy.linalg`` package (numba's BLAS check gets
the two capsule modules only, :mod:`flexjoint._compiled`). A later ``import scipy.linalg``
in the same process is the complete package.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

SRC = str(Path(__file__).resolve().parents[1] / "src")

_CHILD = r"""
import io, json, sys
from contextlib import redirect_stdout
from flexjoint.cli import main
with redirect_stdout(io.StringIO()):
    rc = main(["montecarlo", "--quiet", "--json", "--samples", "8", "--chunk-size", "8"])
seen = {m: m in sys.modules for m in ("matplotlib", "scipy.integrate", "scipy.linalg",
                                      "scipy.linalg.cython_blas", "numba.np.arraymath")}
import numpy as np
import scipy.linalg
a = np.array([[2.0, 1.0], [1.0, 3.0]])
x = scipy.linalg.solve(a, np.array([1.0, 2.0]))
whole = (scipy.linalg.cython_blas is sys.modules["scipy.linalg.cython_blas"]
         and hasattr(scipy.linalg, "cython_lapack") and hasattr(scipy.linalg, "lu_factor"))
print(json.dumps({"rc": rc, "seen": seen, "x": x.tolist(), "whole": whole}))
"""


def test_montecarlo_start_up_imports():
    env = dict(os.environ, PYTHONPATH=SRC + os.pathsep + os.environ.get("PYTHONPATH", ""))
    out = subprocess.run([sys.executable, "-c", _CHILD], capture_output=True, text=True,
                         env=env, check=True, timeout=600)
    res = json.loads(out.stdout.strip().splitlines()[-1])
    assert res["rc"] == 0
    assert res["seen"] == {"matplotlib": False, "scipy.integrate": False,
                           "scipy.linalg": False, "scipy.linalg.cython_blas": True,
                           "numba.np.arraymath": True}
    # the package imported afterwards is the whole one (and solves: 2x + y = 1, x + 3y = 2)
    assert res["whole"] is True
    assert abs(res["x"][0] - 0.2) < 1e-15 and abs(res["x"][1] - 0.6) < 1e-15
