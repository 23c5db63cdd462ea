"""Metrics of a run recorded every k-th period equal the metrics of the same run recorded at
every period: the loop accumulates them at full rate (ftsmc_pin.streaming)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import ftsmc_pin as fp
from ftsmc_pin.result import Result


def _same_metrics(full: fp.Metrics, streamed: fp.Metrics) -> None:
    """Times are sample instants: equal. Sums differ only by summation order (NumPy sums
    pairwise, the loop sequentially): a few ulps of the value for these few thousand samples."""
    a, b = full.as_dict(), streamed.as_dict()
    assert a.keys() == b.keys()
    for key in a:
        if key in ("wall_time_s",):
            continue
        x, y = a[key], b[key]
        if isinstance(x, list):
            assert y is not None and len(x) == len(y), key
            for xi, yi in zip(x, y, strict=True):
                assert (xi is None) == (yi is None), key
                if xi is not None:
                    assert yi == pytest.approx(xi, rel=1e-11, abs=0), key
        elif isinstance(x, float) and y is not None:
            assert y == pytest.approx(x, rel=1e-11, abs=0), key
        else:
            assert x == y, key


def _pair(prep, name, log_every, **changes):
    opts = dataclasses.replace(prep.options, **changes)
    out = []
    for k in (1, log_every):
        p = dataclasses.replace(prep, options=dataclasses.replace(opts))
        p.scenario = dataclasses.replace(prep.scenario, log_every=k)
        out.append(fp.run_prepared(p, name))
    return out


@pytest.fixture(scope="module")
def example2():
    return fp.prepare(fp.load_scenario("paper_example2"), duration=6.0)


@pytest.mark.parametrize("name", ["ftsmc", "boukattaya"])
def test_example2_metrics_do_not_depend_on_log_every(example2, name):
    full, sparse = _pair(example2, name, 7)
    assert full.n_samples == 6001 and sparse.n_samples == 6000 // 7 + 1
    assert "full_rate" not in full.meta and "full_rate" in sparse.meta
    m_full, m_sparse = fp.compute_metrics(full), fp.compute_metrics(sparse)
    _same_metrics(m_full, m_sparse)
    if name == "ftsmc":  # the observer window (t ≥ T_Obs ≈ 4.9 s) and its convergence time
        assert m_full.dhat_rms_error_lagged is not None
        assert m_full.observer_convergence_time_s is not None
    if name == "ftsmc":  # the samples alone miss the period-two chatter of Eq. 30
        meta = {k: v for k, v in sparse.meta.items() if k != "full_rate"}
        sampled = fp.compute_metrics(dataclasses.replace(sparse, meta=meta))
        assert sampled.chattering < 0.5 * m_full.chattering


def test_saturation_and_noise_are_counted_at_every_period(example2):
    limit = np.array([60.0, 30.0])
    full, sparse = _pair(example2, "ftsmc", 10, torque_limit=limit, noise_q=1e-5, noise_v=1e-4)
    m_full, m_sparse = fp.compute_metrics(full), fp.compute_metrics(sparse)
    assert 0 < m_full.saturated_fraction < 1
    _same_metrics(m_full, m_sparse)


def test_a_diverged_run_streams_to_its_last_period(example2):
    """The Ω = 0.4 FTSMC as printed blows up: the last (non-finite) period counts too."""
    prep = fp.prepare(
        fp.load_scenario("paper_example2_variants"), controllers=["ftsmc_omega04"], duration=6.0
    )
    full, sparse = _pair(prep, "ftsmc_omega04", 9)
    assert full.status == sparse.status
    _same_metrics(fp.compute_metrics(full), fp.compute_metrics(sparse))


def test_streamed_metrics_survive_a_save_and_other_bands_use_the_samples(example2, tmp_path):
    full, sparse = _pair(example2, "ftsmc", 5)
    again = Result.load(sparse.save(tmp_path / "r.npz"))
    _same_metrics(fp.compute_metrics(full), fp.compute_metrics(again))
    # another band than the one streamed: computed from the recorded samples, said so by
    # being the samples' value
    other = fp.compute_metrics(again, band=1e-2)
    assert other.band_rad == 1e-2


def test_pendulum_with_its_assumption1_monitor():
    prep = fp.prepare(fp.load_scenario("paper_example1"), controllers=["ftsmc"], duration=4.0)
    full, sparse = _pair(prep, "ftsmc", 4)
    _same_metrics(fp.compute_metrics(full), fp.compute_metrics(sparse))


def test_observer_stack_keeps_the_last_crossing_of_any_later_threshold():
    """The stack of right-to-left maxima, pruned below the running floor, answers "last k
    with v_k ≥ θ" exactly for every θ at or above the final floor (brute force)."""
    from ftsmc_pin import streaming as st

    rng = np.random.default_rng(3)
    n, nv = 3000, 1
    values = np.abs(rng.standard_normal(n)) * np.exp(-np.linspace(0, 8, n)) + 1e-3 * rng.random(n)
    d2 = rng.random(n) ** 2  # the D_a² that the floor is built from
    block = np.zeros(st.block_size(nv, n))
    st.initialize(block, nv, n, 0.0, 0.0, 1e-3, 5e-2)
    arrays = st.N_HEADER
    stacks = arrays + st.N_ARRAYS * nv
    cap = st.stack_capacity(n)
    for k in range(n):
        block[arrays + st.A_D2 * nv] += d2[k]
        st._push(block, 0, arrays, stacks, cap, nv, 0, k, values[k])
    size = int(block[arrays + st.A_STACK_SIZE * nv])
    stack = block[stacks : stacks + 2 * size].reshape(size, 2)
    assert np.all(np.diff(stack[:, 1]) < 0) and np.all(np.diff(stack[:, 0]) > 0)
    floor = 5e-2 * math.sqrt(d2.sum() / n)
    for theta in np.linspace(floor, values.max(), 200):
        brute = np.flatnonzero(values >= theta)
        expected = brute[-1] if brute.size else -1
        kept = stack[stack[:, 1] >= theta]
        got = int(kept[-1, 0]) if kept.size else -1
        assert got == expected, theta
