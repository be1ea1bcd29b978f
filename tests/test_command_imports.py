"""A command imports what it uses (issue 26 item 5): a dense problem never loads scipy.sparse.

``fdiv enumerate --env gridworld`` (the paper's 3x3 grid, dense transitions) runs in a fresh interpreter;
scipy.sparse (about 0.1 s of every command) must not be among its modules, and a sparse MDP still works
once scipy.sparse is loaded by whoever builds one.
"""

from __future__ import annotations

import json
import subprocess
import sys


def test_dense_enumerate_loads_no_scipy_sparse() -> None:
    code = ("import json, sys, io, contextlib\n"
            "from tabular_fdiv_cli.app import main\n"
            "sys.argv = ['fdiv', 'enumerate', '--env', 'gridworld', '--json']\n"
            "out = io.StringIO()\n"
            "with contextlib.redirect_stdout(out):\n"
            "    try:\n        main()\n    except SystemExit as e:\n        assert not e.code, e.code\n"
            "report = json.loads(out.getvalue())\n"
            "print(json.dumps({'sparse': 'scipy.sparse' in sys.modules, 'kl': report['optimal']['kl']['value']}))\n")
    got = json.loads(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                                    check=True).stdout.splitlines()[-1])
    assert got["sparse"] is False
    assert got["kl"] > 0


def test_sparse_mdp_after_a_dense_one() -> None:
    """The sparse test of FiniteMDP reads scipy.sparse from sys.modules: a CSR input is still recognised."""
    code = ("import numpy as np\n"
            "from tabular_fdiv.mdp import FiniteMDP\n"
            "d = FiniteMDP(np.full((2, 1, 2), 0.5), [1, 0], 2)\n"
            "import scipy.sparse as sp\n"
            "s = FiniteMDP(sp.csr_array(np.full((2, 2), 0.5)), [1, 0], 2)\n"
            "print(d.sparse, s.sparse, s == d, s.to_dense() == d, d.to_sparse().sparse)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["False", "True", "True", "True", "True"]
