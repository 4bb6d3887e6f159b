"""The parts' lengths (musculotendon, belly, tendon) of a state: geometry, statics, batch = single."""

from __future__ import annotations

import numpy as np
import pytest

from muscle_ros.model import ConfigError, BatchStepper, chain_from_dict, form, make_stepper
from muscle_ros.model.geometry import deformation, geometry_of, isometric_state
from muscle_ros.model.lengths import PART_NAMES, PartLengths, has_lengths


def _single(chain, stepper) -> PartLengths:
    n = chain.n
    out = stepper.out
    return PartLengths([chain], [0, n], out[0:n], out[n:2 * n], out[2 * n:3 * n], out[3 * n:3 * n + 1])


@pytest.mark.parametrize("name", ["M1_I_A1", "M2_II_B3", "M3_I_C2"])
def test_lengths_agree_with_the_deformation_of_a_transient_state(name):
    chain = form(name)
    st = make_stepper(chain, "des", 1000.0)
    pl = _single(chain, st)
    geo = geometry_of(chain)
    for k in range(120):                       # a transient: lengthening, then activated
        st.step(10.0, 0.0 if k < 60 else 1.0)
    pl.update()
    d = deformation(chain, geo, st.x, st.element_force)
    mt, belly, tendon = pl.position
    assert mt == pytest.approx(d.muscle_length, rel=1e-13)
    assert belly == pytest.approx(d.belly_length, rel=1e-13)
    n = chain.n
    assert tendon == pytest.approx(d.element_length[0] + d.element_length[n - 1], rel=1e-13)
    assert mt == pytest.approx(belly + tendon, rel=1e-13)
    # lengthening speeds: the same combinations of the velocities
    v = st.v
    assert pl.velocity[0] == -v[0]
    assert pl.velocity[1] == pytest.approx(v[n - 1] - v[1], rel=1e-12)
    assert pl.velocity[0] == pytest.approx(pl.velocity[1] + pl.velocity[2], rel=1e-9, abs=1e-15)
    # forces: P_kurcz, the belly elements' mean, the two tendon elements' mean
    f = st.element_force
    assert pl.effort[0] == st.p_kurcz
    assert pl.effort[1] == pytest.approx(np.mean(f[1:n - 1]), rel=1e-12)
    assert pl.effort[2] == pytest.approx((f[0] + f[n - 1]) / 2, rel=1e-12)
    assert len(set(pl.effort)) == 3            # a transient: the parts carry different forces


def test_force_drive_statics_give_the_closed_form_musculotendon_length():
    chain = form("M1_I_A1")
    st = make_stepper(chain, "des", 1000.0)
    pl = _single(chain, st)
    for _ in range(6000):
        st.step(10.0, 0.0)
    pl.update()
    x0 = -10.0 * sum(1.0 / k for k in chain.stiffness)         # closed-form statics, a = 0
    assert pl.position[0] == pytest.approx(0.328 - x0, rel=1e-12)
    xs, fs = isometric_state(chain, 0.0, x0)
    assert pl.position[1] == pytest.approx(0.211986 + xs[-1] - xs[1], rel=1e-10)
    np.testing.assert_allclose(pl.effort, -10.0, rtol=1e-9)
    np.testing.assert_allclose(pl.velocity, 0.0, atol=1e-12)


def test_a_batch_gives_the_single_muscles_bits_and_skips_chains_without_geometry():
    custom = chain_from_dict({"name": "bare", "masses": [0.001, 0.1, 0.001], "stiffness": [3e4, 900, 3e4],
                              "contractile": "belly", "max_internal_force": 20.0})
    assert not has_lengths(custom)
    chains = [form("M1_I_A1"), custom, form("M3_II_B2"), form("M2_I_C1")]
    b = BatchStepper.build(chains, ["des", "des", "ide", "des"], 1000.0)
    pl = PartLengths(chains, b.offsets, b.surface_x, b.surface_v, b.surface_f, b.p_kurcz)
    assert pl.muscles == (0, 2, 3)
    assert pl.names(["a", "b", "c", "d"])[:4] == ["a/musculotendon", "a/belly", "a/tendon", "c/musculotendon"]
    singles = [make_stepper(c, s, 1000.0) for c, s in zip(chains, ["des", "des", "ide", "des"], strict=True)]
    rng = np.random.default_rng(3)
    for _ in range(50):
        f, a = rng.normal(0, 5, 4), rng.uniform(0, 1, 4)
        b.step(f, a, np.zeros(4), np.zeros(4, dtype=np.int8))
        for i, st in enumerate(singles):
            st.step(f[i], a[i])
    pl.update()
    for k, i in enumerate(pl.muscles):
        one = _single(chains[i], singles[i])
        one.update()
        assert one.position.tolist() == pl.position[3 * k:3 * k + 3].tolist()
        assert one.velocity.tolist() == pl.velocity[3 * k:3 * k + 3].tolist()
        assert one.effort.tolist() == pl.effort[3 * k:3 * k + 3].tolist()
    assert tuple(_single(chains[0], singles[0]).names()) == PART_NAMES


def test_geometry_on_a_two_point_chain_is_refused():
    two = chain_from_dict({"name": "two", "masses": [0.01, 0.01], "stiffness": [3e4, 3e4], "contractile": [0],
                           "max_internal_force": 20.0,
                           "metadata": {"belly_length": 0.2, "musculotendon_length": 0.3, "tendon_diameter": 0.004}})
    with pytest.raises(ConfigError, match="at least 3 points"):
        has_lengths(two)


@pytest.mark.parametrize("name", ["M1_I_A1", "M3_II_C3"])
def test_a_series_gives_each_ticks_bits(name):
    """lengths_series (one update over all samples) = a single muscle's update per sample, bit for bit."""
    from muscle_ros.model.lengths import lengths_series

    chain = form(name)
    st = make_stepper(chain, "des", 1000.0)
    pl = _single(chain, st)
    rows, xs, vs, fs, pk = [], [], [], [], []
    for k in range(200):
        st.step(5.0 + k % 7, 0.0 if k < 80 else 0.3 + 0.001 * k)
        pl.update()
        rows.append(np.concatenate([pl.position, pl.velocity, pl.effort]))
        xs.append(st.x.copy())
        vs.append(st.v.copy())
        fs.append(st.element_force.copy())
        pk.append(st.p_kurcz)
    got = lengths_series(chain, np.array(xs), np.array(vs), np.array(fs), np.array(pk))
    assert got.shape == (200, 9)
    assert np.array_equal(got, np.array(rows))
    assert lengths_series(chain, np.array(xs[:1]), np.array(vs[:1]), np.array(fs[:1]), np.array(pk[:1])).tolist() \
        == [rows[0].tolist()]
    assert lengths_series(chain, np.zeros((0, chain.n)), np.zeros((0, chain.n)), np.zeros((0, chain.n)),
                          np.zeros(0)).shape == (0, 9)
