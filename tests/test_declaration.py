"""The traced fields' one declaration (``traced(default, at=LEAF, tune=...)`` in the
sections) walked field by field: a field declared with its leaf is found there, set
through ``--set``'s strings and batched as a sweep batches it, and, where tunable, read
and written by tuning at that leaf (that every traced field reaches the inputs at all:
tests/test_experiments.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from nacjax.experiments import batch_inputs, with_overrides
from nacjax.scenario.common import ConfigError
from nacjax.scenario.fields import get, leaves, parse_set, sections, traced_fields, tunable
from nacjax.scenario.fields import paths as paths_of
from nacjax.scenario.registry import registered
from nacjax.tuning import TUNABLE, param_space
from nacjax.tuning.params import _access


def _one_per_kind():
    """One registered scenario for each combination of section classes."""
    kinds = {}
    for reg in registered().values():
        cfg = reg.config()
        kinds.setdefault(tuple(type(s) for s in sections(cfg).values()), cfg)
    return list(kinds.values())


SCENARIOS = _one_per_kind()


def _other_value(cfg, path):
    """``(config, value)``: ``cfg`` with ``path`` set, through ``--set``'s strings, to a
    value it accepts that differs from the current one."""
    v = get(cfg, path)
    if isinstance(v, bool):
        candidates = [not v]
    elif isinstance(v, tuple):
        candidates = [tuple(2.0 * x + 0.1 for x in v)]
    elif isinstance(v, int):
        candidates = [v + 7]
    else:
        candidates = [2.0 * v + 0.5 if math.isfinite(v) else 1.0, 1.0, 2.0, 0.5, 3.0]
    for new in candidates:
        text = ",".join(map(str, new)) if isinstance(new, tuple) else str(new)
        try:
            return with_overrides(cfg, parse_set([f"{path}={text}"])), new
        except ConfigError:
            continue
    raise AssertionError(f"{cfg.name}: no other value of {path} accepted")


def _leaf(pair, at):
    return np.asarray(_access(at)[0](*pair))


@pytest.fixture(scope="module", params=SCENARIOS, ids=lambda c: c.name)
def walked(request):
    """A scenario, and a sweep-style batch: the scenario first, then one config per
    traced field with that field changed."""
    cfg = request.param
    if "plant.gap_stages" in paths_of(cfg):  # the gap's stages in every config of the batch
        cfg = with_overrides(cfg, {"plant.gap_stages": True})
    paths = sorted(traced_fields(cfg))
    changed = [_other_value(cfg, p) for p in paths]
    inputs, schedule = batch_inputs([cfg] + [c for c, _ in changed])
    return cfg, paths, changed, (inputs, schedule)


def test_a_declared_leaf_holds_the_value_set_and_batched(walked):
    cfg, paths, changed, batch = walked
    declared = leaves(cfg)
    assert declared, "no field declares its leaf"
    for i, path in enumerate(paths, start=1):
        if path not in declared:
            continue
        leaf = _leaf(batch, declared[path])
        old, new = get(cfg, path), changed[i - 1][1]
        for row, value in ((0, old), (i, new)):
            want = np.broadcast_to(np.asarray(value, np.float32), leaf[row].shape)
            np.testing.assert_array_equal(leaf[row], want, err_msg=f"{cfg.name}: {path}")


def test_tuning_reads_and_writes_each_tunable_field_at_its_leaf(walked):
    """Tuning's vector holds the config's value; writing a value there gives the leaf
    the config with that value builds; the value tuning reports sets that config."""
    cfg, paths, changed, batch = walked
    import jax

    assert set(tunable(cfg)) == set(TUNABLE)
    first = jax.tree_util.tree_map(lambda x: x[0], batch)
    for path in TUNABLE:
        i = paths.index(path) + 1
        other_cfg, new = changed[i - 1]
        space = param_space([path], *first)
        old = np.asarray(get(cfg, path), np.float64)
        got = np.exp(np.asarray(space.read(*first), np.float64))
        np.testing.assert_allclose(
            got, np.broadcast_to(np.maximum(old, 1e-4), got.shape), rtol=1e-6
        )
        target = jax.tree_util.tree_map(lambda x, i=i: x[i], batch)
        z = np.log(np.asarray(_leaf(target, leaves(cfg)[path]), np.float64)).ravel()
        written = space.write(*first, z)
        np.testing.assert_allclose(
            _leaf(written, leaves(cfg)[path]), _leaf(target, leaves(cfg)[path]), rtol=1e-6
        )
        reported = np.asarray(get(with_overrides(cfg, {path: space.values(z)[path]}), path))
        want = np.asarray(get(other_cfg, path), np.float64)
        np.testing.assert_allclose(reported, np.broadcast_to(want, reported.shape), rtol=1e-6)
        assert np.shape(reported) in ((), (want.size,), _leaf(target, leaves(cfg)[path]).shape)


def test_a_reality_gap_is_a_program_of_its_own_unless_its_stages_are_kept():
    """A sweep over ``plant.gap`` from 0 groups its configs by whether they carry the gap
    (two programs); with ``plant.gap_stages`` they share one."""
    from nacjax.scenario.program import group_by_static

    cfg = registered()["baxter-exp1"].config()
    configs = [with_overrides(cfg, {"plant.gap": g}) for g in (0.0, 0.1, 0.2)]
    assert sorted(map(len, group_by_static(configs).values())) == [1, 2]
    kept = [with_overrides(c, {"plant.gap_stages": True}) for c in configs]
    assert len(group_by_static(kept)) == 1
