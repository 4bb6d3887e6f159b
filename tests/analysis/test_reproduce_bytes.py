"""``muscle-ros reproduce`` is reproducible: a cold and a warm derivation cache give the same bytes,
also when the second run uses another BLAS kernel (rounding-level numbers are given as bounds,
the others at their stable digits).

Two runs of a subset of forms (~12–18 s each on the 2-core test machine; the full 54-form run takes
~20–26 s, so the pair ~45 s): the forms whose numbers moved most between OpenBLAS kernels before
(M1_I_A1 as written 7.5e-09 / 8.0e-08 %, M2_I_C2 and M2_II_C1 float64 roots, M3_I_B1 the worst as
written) plus M1_I_B1 and M3_I_C1; every table and figure of the report is still written."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow

FORMS = "M1_I_A1,M1_I_B1,M2_I_C2,M2_II_C1,M3_I_B1,M3_I_C1"


def _has_avx2() -> bool:
    try:
        return " avx2" in Path("/proc/cpuinfo").read_text()
    except OSError:
        return False


def _reproduce(out: Path, cache: Path, extra_env: dict[str, str]) -> None:
    env = {**os.environ, "MUSCLE_ROS_CACHE": str(cache), **extra_env}
    argv = [sys.executable, "-m", "muscle_ros", "reproduce", "--out", str(out), "--forms", FORMS]
    proc = subprocess.run(argv, env=env, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr
    assert "report written to" in proc.stdout


def _files(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def test_reproduce_twice_cold_then_warm_gives_the_same_bytes(tmp_path):
    cache = tmp_path / "cache"
    cache.mkdir()
    _reproduce(tmp_path / "cold", cache, {})
    assert any(cache.rglob("*.json")), "the first run derived nothing into the empty cache"
    # the warm run, with another OpenBLAS kernel where the CPU has one (x86-64 with AVX2): the numbers
    # that depend on it (float64 rounding of the stepping) must not reach the report
    other_kernel = {"OPENBLAS_CORETYPE": "Haswell"} if _has_avx2() else {}
    _reproduce(tmp_path / "warm", cache, other_kernel)
    cold, warm = _files(tmp_path / "cold"), _files(tmp_path / "warm")
    assert "reproduction.md" in cold and len([f for f in cold if f.endswith(".png")]) >= 8
    assert cold.keys() == warm.keys()
    differ = [f for f in cold if cold[f] != warm[f]]
    if differ and "reproduction.md" in differ:
        import difflib

        diff = "\n".join(difflib.unified_diff(cold["reproduction.md"].decode().splitlines(),
                                              warm["reproduction.md"].decode().splitlines(), lineterm="", n=0))
        pytest.fail(f"files differ: {differ}\n{diff[:4000]}")
    assert not differ, differ
