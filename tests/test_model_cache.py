"""The IDE coefficient cache: written once, read back identical, robust to junk."""

import json

import numpy as np

from muscle_ros.model import form
from muscle_ros.model import ide_coefficients as mod


def test_cache_round_trip(tmp_path, monkeypatch) -> None:
    monkeypatch.setenv("MUSCLE_ROS_CACHE", str(tmp_path))
    chain = form("M3_II_A2")
    first = mod.ide_coefficients(chain)
    files = list((tmp_path / "ide").glob("*.json"))
    assert len(files) == 1
    calls = []
    monkeypatch.setattr(mod, "derive_ide_coefficients", lambda c: calls.append(c))
    again = mod.ide_coefficients(chain)
    assert calls == []                                      # served from the cache
    np.testing.assert_array_equal(again.s, first.s)
    np.testing.assert_array_equal(again.f, first.f)
    assert again.static_stiffness == first.static_stiffness
    # a chain that differs only in F_max shares the coefficients
    mod.ide_coefficients(chain.with_max_internal_force(35.0))
    assert calls == []
    # a corrupt file is re-derived, not trusted
    files[0].write_text("{not json")
    monkeypatch.undo()
    monkeypatch.setenv("MUSCLE_ROS_CACHE", str(tmp_path))
    fresh = mod.ide_coefficients(chain)
    np.testing.assert_array_equal(fresh.s, first.s)
    assert json.loads(files[0].read_text())["version"] == 1
