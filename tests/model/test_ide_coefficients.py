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
    assert json.loads(files[0].read_text())["version"] == mod._VERSION


def test_cache_keeps_empty_axes(tmp_path, monkeypatch) -> None:
    """A chain without contractile elements has C and F with an empty axis; a cache hit keeps it."""
    from muscle_ros.model import chain_from_dict, make_stepper

    monkeypatch.setenv("MUSCLE_ROS_CACHE", str(tmp_path))
    chain = chain_from_dict({"masses": [0.01, 0.02, 0.01], "stiffness": [900.0, 1200.0, 800.0], "contractile": []})
    first = mod.ide_coefficients(chain)
    again = mod.ide_coefficients(chain)                     # from the cache
    assert again.c.shape == first.c.shape == (4, 0) and again.f.shape == first.f.shape == (2, 0, 4)
    st = make_stepper(chain, "ide")                         # built from the cached coefficients
    st.step(1.0, 1.0)
    assert np.all(np.isfinite(st.x)) and st.x[0] < 0
