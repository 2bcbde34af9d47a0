"""numba's disk cache of the kernels never serves machine code older than the sources.

numba keys a cached kernel by its own file, so after a change to a kernel it calls in another
module it would run the old code; :mod:`drake_coop.math.jit` drops the package's cache whenever any
source changed. This test changes ``so3.cross3`` in a copy of the package and checks that
``impedance.follower_law`` (cached, in another file) follows.
"""

import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import drake_coop

PROBE = textwrap.dedent("""
    import numpy as np
    from drake_coop.math.impedance import follower_acceleration
    leader = (np.zeros(3), np.eye(3), np.array([0, 0, 0, 1.0, 0, 0]), np.zeros(6))
    follower = (np.zeros(3), np.eye(3), np.array([0, 0, 0, 0, 1.0, 0]))
    print(follower_acceleration(leader, follower, np.eye(6), np.eye(6), np.eye(6))[0][3])
""")


def _alpha_x(root: Path) -> float:
    result = subprocess.run([sys.executable, "-c", PROBE], cwd=root, capture_output=True,
                            text=True, check=True)
    return float(result.stdout)


def test_a_change_in_another_module_recompiles_the_cached_kernel(tmp_path):
    package = tmp_path / "drake_coop"
    shutil.copytree(Path(drake_coop.__file__).parent, package,
                    ignore=shutil.ignore_patterns("__pycache__"))
    assert _alpha_x(tmp_path) == 1.0
    assert list(package.glob("math/__pycache__/impedance.follower_law-*.nbi"))  # cached
    so3 = package / "math" / "so3.py"
    source = so3.read_text()
    original = "    out[0] = a[1] * b[2] - a[2] * b[1]\n"
    assert original in source
    so3.write_text(source.replace(original, "    out[0] = 100.0\n"))  # a wrong cross product
    assert _alpha_x(tmp_path) == 101.0
    so3.write_text(source)
    assert _alpha_x(tmp_path) == 1.0
