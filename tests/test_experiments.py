"""The paper's scenarios: config checks, and short runs of each end to end.

The short runs keep each scenario's event structure, compressed in time, so
the files, the table shapes and the schedule are checked without the full
horizons (those run in ``nacjax experiment``; results under ``results/``).
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from nacjax import experiments as ex
from nacjax.cli import main as cli_main
from nacjax.scenario.registry import registered

SHORT_PENDULUM = {
    "duration_s": 6.0,
    "friction_switch_s": 1.0,
    "adapt_on_s": 2.0,
    "collect_on_s": 2.0,
    "first_update_s": 3.0,
    "slow_period_s": 1.0,
    "latency_s": 0.5,
    "buffer_s": 1.0,
    "update_steps": 20,
}

SHORT_EXP2 = {
    "duration_s": 2.5,
    "window_s": 0.5,
    "payload_s": 0.5,
    "adapt_on_s": 1.0,
    "collect_on_s": 1.0,
    "first_update_s": 1.5,
    "slow_period_s": 0.5,
    "buffer_s": 0.5,
    "update_steps": 10,
}


@pytest.mark.parametrize(
    "name,overrides,match",
    [
        ("baxter-exp2", {"bogus": 1}, "unknown field"),
        ("baxter-exp2", {"P": -1.0}, "P must be finite and > 0"),
        ("baxter-exp2", {"lam": "[1, 2]"}, "lam needs 1 or 7 values"),
        ("baxter-exp2", {"collect_on_s": 80.0}, "events out of order"),
        ("baxter-exp2", {"slow_period_s": 0.3}, "multiple of block_s"),
        ("baxter-exp2", {"latency_s": 0.3}, "latency_s = 0.3 s must be a multiple of block_s"),
        ("pendulum-friction", {"static_after": 0.1}, "static_after must be >= coulomb_after"),
        ("pendulum-friction", {"update_steps": "many"}, "cannot read"),
        ("baxter-exp2", {"update.holdout": 1}, "update.holdout must be 0"),
    ],
)
def test_bad_config_is_refused_with_the_field_named(name, overrides, match):
    with pytest.raises(ex.ConfigError, match=match):
        cfg = ex.get_config(name, overrides)
        if name == "baxter-exp2":
            cfg.gains(7)


def test_fields_are_set_by_path_by_name_and_by_their_earlier_flat_names():
    """``--set controller.lam=…``, ``--set lam=…`` (one section has it) and the flat
    names of earlier ``config.json`` files all reach the same field; an ambiguous name
    is refused with the paths to choose from."""
    from nacjax.scenario.arms import SinusoidSection
    from nacjax.scenario.fields import config_dict, flatten, with_overrides

    base = ex.get_config("baxter-exp2")
    by_path = ex.get_config(
        "baxter-exp2",
        {"controller.lam": "[1, 2, 3, 4, 5, 6, 7]", "update.steps": 3, "reference.seed": 5},
    )
    by_name = ex.get_config(
        "baxter-exp2", {"lam": "1,2,3,4,5,6,7", "steps": "3", "reference.seed": 5}
    )
    flat = ex.get_config(
        "baxter-exp2", {"lam": [1, 2, 3, 4, 5, 6, 7], "update_steps": 3, "ref_seed": 5}
    )
    nested = ex.get_config(
        "baxter-exp2",
        {
            "controller": {"lam": [1, 2, 3, 4, 5, 6, 7]},
            "update": {"steps": 3},
            "reference": {"seed": 5},
        },
    )
    assert by_path == by_name == flat == nested != base
    assert by_path.controller.lam == (1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0)
    assert (by_path.update.steps, by_path.reference.seed, by_path.run.seed) == (3, 5, 0)
    assert ex.get_config("baxter-exp2", {"controller": "pd"}).controller.kind == "pd"
    assert ex.get_config("baxter-exp2", {"seed": 4}).run.seed == 4  # the noise seed, as before
    # a config.json read back (nested, or flattened to paths) is the same config
    assert ex.get_config("baxter-exp2", config_dict(by_path)) == by_path
    assert ex.get_config("baxter-exp2", flatten(config_dict(by_path))) == by_path
    with pytest.raises(ex.ConfigError, match="unknown field"):
        ex.get_config("baxter-exp2", {"controller.bogus": 1})
    with pytest.raises(ex.ConfigError, match=r"lam needs 1 or 7 values"):
        ex.get_config("baxter-exp2", {"controller.lam": "[1, 2]"}).gains(7)

    @dataclasses.dataclass(frozen=True)
    class SeededSinusoid(SinusoidSection):
        seed: int = 0

    @dataclasses.dataclass(frozen=True)
    class TwoSeeds(ex.PendulumFriction):
        reference: SeededSinusoid = SeededSinusoid()

    with pytest.raises(ex.ConfigError, match="ambiguous, say which: run.seed, reference.seed"):
        with_overrides(TwoSeeds(), {"seed": 1})
    assert with_overrides(TwoSeeds(), {"reference.seed": 1}).reference.seed == 1


def test_events_after_the_end_are_warned_of():
    """A shortened run whose events never happen (adaptation at 15 s, 10 s long) says
    so instead of reporting two identical systems without a word."""
    w = ex.get_config("pendulum-friction", {"duration_s": 10}).warnings()
    assert any(x.startswith("law.adapt_on_s = 15 s is not before the end") for x in w), w
    assert any(x.startswith("schedule.first_update_s = 21 s") for x in w), w
    assert any(x.startswith("plant.friction_switch_s") for x in w) is False
    assert ex.get_config("pendulum-friction").warnings() == []
    assert ex.get_config("baxter-exp2").warnings() == []


def test_a_finished_experiment_is_not_replaced_without_force(tmp_path, capsys):
    (tmp_path / "metrics.json").write_text("{}")
    assert cli_main(["experiment", "pendulum-friction", "--out", str(tmp_path), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "holds a finished experiment" in err and "--force" in err
    assert (tmp_path / "metrics.json").read_text() == "{}"


def test_unknown_scenario_and_bad_set_give_one_line_errors(capsys, tmp_path):
    with pytest.raises(SystemExit):
        cli_main(["experiment", "nope"])
    assert "invalid choice" in capsys.readouterr().err
    assert cli_main(["experiment", "baxter-exp2", "--out", str(tmp_path), "--set", "P"]) == 2
    assert "--set needs NAME=VALUE" in capsys.readouterr().err


def test_paper_defaults_are_the_papers_where_not_listed_as_deviations():
    c = ex.BaxterExp2()
    assert c.controller.lam == (3.0, 6.0, 3.0, 20.0, 10.0, 10.0, 10.0)
    assert c.controller.ks == (0.1, 0.01, 0.01, 0.1, 0.01, 0.01, 0.01)
    assert (
        c.controller.k1,
        c.controller.k2,
        c.plant.payload_kg,
        c.plant.payload_s,
        c.law.adapt_on_s,
    ) == ((0.2,), (0.1,), 0.6, 25.0, 50.0)
    assert (c.schedule.first_update_s, c.schedule.slow_period_s, c.run.duration_s) == (
        75.0,
        25.0,
        125.0,
    )
    # the calibrated arm at the paper's 100 Hz and P; the ideal plant needs 500 Hz
    # with the normalised law: the paper's P means the same rate for any network
    assert (c.plant.drive, c.run.control_hz, c.law.P, c.controller.network) == (
        "rethink",
        100.0,
        0.05,
        "baxter-rethink",
    )
    assert c.law.modification_tuple() == ("normalised",) and c.law.gamma == 1.0
    assert {"plant.drive", "controller.k", "law.modifications", "controller.network"} <= set(
        registered()["baxter-exp2"].deviations
    )
    assert "run.control_hz" not in registered()["baxter-exp2"].deviations
    ideal = ex.BaxterExp2Ideal()
    assert ideal.law.modification_tuple() == ()  # the ideal plant keeps the paper's law
    assert (ideal.plant.drive, ideal.run.control_hz, ideal.law.P, ideal.controller.network) == (
        "ideal",
        500.0,
        0.005,
        "baxter",
    )
    assert {"plant.drive", "run.control_hz", "controller.k", "law.P"} <= set(
        registered()["baxter-exp2-ideal"].deviations
    )
    p = ex.PendulumFriction()
    assert (
        p.plant.friction_switch_s,
        p.law.adapt_on_s,
        p.schedule.first_update_s,
        p.schedule.slow_period_s,
    ) == (
        5.0,
        15.0,
        21.0,
        6.0,
    )
    assert p.schedule.first_update_s + p.schedule.latency_s == 21.5


def test_pendulum_friction_short_run(tmp_path, capsys):
    m = ex.run_experiment("pendulum-friction", tmp_path, SHORT_PENDULUM, progress=True).metrics
    # progress while it runs: the simulated time reached, up to the end
    assert "6 / 6 s simulated (100 %)" in capsys.readouterr().err
    for f in ("config.json", "metrics.json", "table.md", "tracking_error.png"):
        assert (tmp_path / f).stat().st_size > 0
    saved = json.loads((tmp_path / "metrics.json").read_text())
    assert saved["windows"] == m["windows"]
    sys1, sys2 = saved["systems"]["I"], saved["systems"]["II"]
    # updates start at 3, 4, 5 s (none at the final block), none for system II
    assert [u["start_s"] for u in sys1["updates"]] == [3.0, 4.0, 5.0]
    assert sys2["updates"] == []
    # both systems are the same rollout until the first update takes effect (3.5 s)
    n_same = sum(1 for a, b in m["windows"] if b <= 3.0)
    assert sys1["frobenius"][:n_same] == sys2["frobenius"][:n_same]
    assert not sys1["diverged"] and not sys2["diverged"]
    cfg = json.loads((tmp_path / "config.json").read_text())
    assert cfg["config"]["run"]["duration_s"] == 6.0 and "gains" in cfg["deviations_from_paper"]


def test_baxter_exp2_short_run_has_the_issue_shape(tmp_path):
    m = ex.run_experiment(
        "baxter-exp2", tmp_path, {**SHORT_EXP2, "more_seeds": "[102]"}, progress=False
    ).metrics
    saved = json.loads((tmp_path / "metrics.json").read_text())
    more = saved["more_seeds"]  # the same pair on another reference, in the same batch
    assert more["seeds"] == [102]
    for s in ("I", "II"):
        (f,) = more[s]["frobenius"]
        assert len(f) == 5 and all(math.isfinite(x) and x > 0 for x in f)
        assert more[s]["frobenius_spread"]["median"] == f
    # another reference is another rollout: its error differs from seed 101's
    assert more["II"]["frobenius"][0] != saved["systems"]["II"]["frobenius"]
    assert "reference seeds 102" in (tmp_path / "table.md").read_text()
    # each system's final network against the exact model over the last window
    for s in ("I", "II"):
        ff = saved["systems"][s]["feedforward"]
        assert ff["window"] == [2.0, 2.5] and len(ff["error"]) == 7
        assert np.all(np.isfinite(ff["ratio"])) and len(more[s]["feedforward_error"]) == 1
    assert "Feedforward error in [2,2.5] s" in (tmp_path / "table.md").read_text()
    assert saved["windows"] == [[0.0, 0.5], [0.5, 1.0], [1.0, 1.5], [1.5, 2.0], [2.0, 2.5]]
    for s in ("I", "II"):
        f = saved["systems"][s]["frobenius"]
        assert len(f) == 5 and all(math.isfinite(x) and x > 0 for x in f)
    assert saved["systems"]["I"]["frobenius"][:3] == saved["systems"]["II"]["frobenius"][:3]
    assert [u["start_s"] for u in m["systems"]["I"]["updates"]] == [1.5, 2.0]
    assert (tmp_path / "tracking_error.png").stat().st_size > 0


def test_baxter_exp1_short_run_through_the_cli(tmp_path, capsys):
    rc = cli_main(
        ["experiment", "baxter-exp1", "--out", str(tmp_path), "--quiet", "--set", "duration_s=0.5"]
    )
    assert rc == 0
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert len(m["joints"]) == 7
    for c in ("pd", "adaptive"):
        assert len(m["controllers"][c]["l2"]) == 7 and len(m["controllers"][c]["linf"]) == 7
        assert np.all(np.isfinite(m["controllers"][c]["l2"]))
    assert m["samples"] == 50  # 0.5 s at the 100 Hz metric rate
    more = m["more_seeds"]  # the default: five more reference seeds, one batch
    assert more["seeds"] == [102, 103, 104, 105, 106]
    imp = np.array(more["l2_improvement_percent"])
    assert imp.shape == (5, 7) and np.all(np.isfinite(imp))
    spread = more["l2_improvement_spread"]
    np.testing.assert_allclose(spread["median"][:7], np.median(imp, 0))
    np.testing.assert_allclose(spread["median"][7], np.median(imp.mean(1)))
    assert more["diverged"] == {"pd": [False] * 5, "adaptive": [False] * 5}
    assert "ℓ2 improvement" in capsys.readouterr().out


def test_exp1_checks_every_reference_it_reports():
    """Another reference seed where a controller diverged is named in the warnings and
    the table, and left out of the spread; one where the adaptive controller loses to PD
    is named with its joints."""
    from nacjax.experiments import exp1, tables

    more = {
        "seeds": [102, 103, 104],
        "l2_improvement_percent": [[50.0, 40.0], [-20.0, 30.0], [-300.0, -500.0]],
        "l2_improvement_spread": tables.spread([[50.0, 40.0, 45.0], [-20.0, 30.0, 5.0]]),
        "diverged": {"pd": [False, False, False], "adaptive": [False, False, True]},
    }
    warnings = exp1.exp1_seed_warnings(more, ("s0", "s1"))
    assert any("reference seed 104 adaptive diverged" in w for w in warnings)
    assert any("worse than PD at other references: seed 103 on s0" in w for w in warnings)
    assert not any("seed 104 on" in w for w in warnings)  # named as diverged, not as worse
    lines = "\n".join(tables.exp1_more_seeds_lines(more, ("s0", "s1")))
    assert "over reference seeds 102, 103:" in lines
    assert "Diverged at reference seeds 104 (not in the spread)" in lines


def test_the_same_experiment_twice_is_bit_identical(tmp_path):
    a = ex.run_experiment(
        "pendulum-friction", tmp_path / "a", SHORT_PENDULUM, progress=True
    ).metrics
    b = ex.run_experiment(
        "pendulum-friction", tmp_path / "b", SHORT_PENDULUM, progress=True
    ).metrics
    a.pop("wall_s"), b.pop("wall_s")
    assert a == b


def test_tuned_scenarios_change_only_what_they_document():
    """Each ``*-tuned`` scenario is a variant of the ``*-ideal`` one that differs in the
    fields it sets and its deviations name (and no others); its network has the position
    feature."""
    from nacjax import checkpoint
    from nacjax.scenario.fields import get, paths

    for name, reg in registered().items():
        if not name.endswith("-tuned"):
            continue
        paper = registered()[name.removesuffix("-tuned") + "-ideal"].config()
        tuned = reg.config()
        changed = {p for p in paths(paper) if get(paper, p) != get(tuned, p)}
        documented = {k.strip() for key in reg.deviations for k in key.split(",")}
        # a variant: its base and the values it sets, each documented
        assert reg.config.base == paper.name
        assert changed and changed <= set(reg.config.overrides) <= documented, (name, changed)
        net, _, _ = checkpoint.shipped(tuned.controller.network)
        assert net.config.position_feature


def test_the_dead_zone_width_reaches_the_law():
    """``--set modifications=dead_zone --set dead_zone=W``: the law gets width W (a width
    left out would run a dead zone of 0, which never acts)."""
    cfg = ex.get_config(
        "pendulum-friction", {"law.modifications": "dead_zone", "law.dead_zone": 0.3}
    )
    assert cfg.law.modification_tuple() == ("dead_zone",)
    assert float(cfg.gains(1).adaptation.dead_zone) == pytest.approx(0.3)
    inputs, _ = cfg.traced_inputs(cfg.make_plant())
    assert float(inputs.gains.adaptation.dead_zone) == pytest.approx(0.3)
    with pytest.raises(ex.ConfigError, match="dead_zone"):
        ex.get_config("pendulum-friction", {"dead_zone": -1.0})


def _nudged(field, value):
    """A valid other value of a traced field (event times stay on the 0.5 s block and in
    order)."""
    if field.endswith("_s"):
        return value + 0.5 if math.isfinite(value) else 30.0
    if isinstance(value, bool):
        return not value
    if isinstance(value, tuple):
        return tuple(1.2 * v for v in value)
    if isinstance(value, int):
        return value + 1
    return 1.2 * value if value else 0.1


@pytest.mark.parametrize("name", ["pendulum-friction", "baxter-exp2", "baxter-soak"])
def test_every_traced_field_reaches_the_inputs_and_shares_the_program(name):
    """A field declared traced is batched into one program with its default: changing it
    keeps the static key and changes some leaf of the rollout's inputs or schedule (a
    traced field that never reached them would be silently ignored by a sweep)."""
    import jax

    from nacjax.scenario.fields import get, paths, static_key, traced_fields

    # a reality gap in every config (whether it is carried shapes the program; at size 0
    # its seed draws nothing)
    gapped = "plant.gap_stages" in paths(ex.get_config(name))
    keep = {"plant.gap_stages": True, "plant.gap": 0.1} if gapped else {}
    base = ex.get_config(name, keep)
    plant = base.make_plant()
    leaves = [np.asarray(x) for x in jax.tree_util.tree_leaves(base.traced_inputs(plant))]
    fields = sorted(traced_fields(base))
    assert {
        "controller.lam",
        "law.P",
        "schedule.slow_period_s",
        "update.learning_rate",
        "run.seed",
    } <= set(fields)
    for field in fields:
        other = ex.get_config(name, {**keep, field: _nudged(field, get(base, field))})
        assert static_key(other) == static_key(base), field
        new = [np.asarray(x) for x in jax.tree_util.tree_leaves(other.traced_inputs(plant))]
        assert len(new) == len(leaves)
        assert any(
            a.shape != b.shape or not np.array_equal(a, b) for a, b in zip(leaves, new, strict=True)
        ), f"{name}: traced field {field} does not reach the rollout inputs"


@pytest.mark.parametrize("name", ["pendulum-friction", "baxter-exp2", "baxter-soak"])
def test_a_batch_built_part_by_part_is_every_rollout_built_alone(name):
    """``batch_inputs`` builds each part once per distinct value of the sections it
    reads: the batch equals every config's own ``traced_inputs`` stacked, bit for bit,
    for configs that each change one traced field (and repeat, and share seeds)."""
    import jax

    from nacjax.scenario.fields import get, paths, traced_fields
    from nacjax.scenario.program import batch_inputs

    gapped = "plant.gap_stages" in paths(ex.get_config(name))
    keep = {"plant.gap_stages": True, "plant.gap": 0.1} if gapped else {}
    base = ex.get_config(name, keep)
    changed = [
        ex.get_config(name, {**keep, f: _nudged(f, get(base, f))})
        for f in sorted(traced_fields(base))
    ]
    configs = [base, *changed, base, changed[0], ex.get_config(name, {**keep, "run.seed": -3})]
    inputs, schedule = batch_inputs(configs)
    plant = base.make_plant()
    alone = [c.traced_inputs(plant) for c in configs]
    for part, got in (("inputs", inputs.replace(initial=None)), ("schedule", schedule)):
        want = jax.tree_util.tree_map(
            lambda *xs: np.stack(xs), *[a[part == "schedule"] for a in alone]
        )
        flat_got, tree_got = jax.tree_util.tree_flatten(got)
        flat_want, tree_want = jax.tree_util.tree_flatten(want)
        assert tree_got == tree_want
        for a, b in zip(flat_got, flat_want, strict=True):
            assert np.asarray(a).dtype == b.dtype and np.array_equal(np.asarray(a), b), part


@pytest.mark.parametrize("name, physics", [("pendulum-friction", "mjx"), ("baxter-exp2", "c")])
def test_a_batch_starts_where_the_plant_resets_each_rollout(name, physics):
    """The state at time 0 is reset once per distinct initial position (padded to a
    power of two) and taken into the batch: it equals the compiled reset of the whole
    batch, every rollout at its own initial position, bit for bit."""
    import jax

    from nacjax import _xla
    from nacjax.plants import reset
    from nacjax.scenario.program import batch_inputs

    base = ex.get_config(name, {"run.physics": physics})
    # three distinct references (the pendulum's: initial errors), padded to four
    field, scale = (
        ("reference.seed", 1) if name == "baxter-exp2" else ("reference.initial_error", 0.01)
    )
    configs = [ex.with_overrides(base, {field: scale * s}) for s in [7, 8, 7, 9, 8, 7]]
    inputs, _ = batch_inputs(configs)
    plant = base.make_plant()
    want = _xla.jit(jax.vmap(lambda q0: reset(plant, q0)))(inputs.q0)
    for a, b in zip(*map(jax.tree_util.tree_leaves, (inputs.initial, want)), strict=True):
        assert np.array_equal(np.asarray(a), np.asarray(b))
    assert len({tuple(q) for q in np.asarray(inputs.q0)}) == 3


def test_a_rate_changed_with_the_buffer_rate_builds_its_program_inputs():
    """The plant of a program is made from a whole config: one of its plant and run
    fields alone (50 Hz with the default 100 Hz buffer) would not be valid."""
    from nacjax.scenario.program import batch_inputs

    cfg = ex.get_config(
        "pendulum-friction", {"run.control_hz": 50.0, "run.metric_hz": 50.0, "buffer_hz": 50.0}
    )
    inputs, _ = batch_inputs([cfg])
    assert inputs.q0.shape == (1, 1)


@pytest.mark.parametrize("name", list(registered()))
def test_every_registered_scenario_passes_its_own_checks(name):
    """What the project ships runs: no scenario is refused by the checks made before
    compiling (the sampled-loop check among them, which applies to arms of one's own)."""
    ex.get_config(name).preflight()


def test_a_run_too_short_for_any_window_is_one_message(tmp_path):
    """pendulum-friction's windows start at 2 s: a 1 s run is refused by name before
    anything runs (it ended in an IndexError inside the protocol)."""
    with pytest.raises(ex.ConfigError, match="holds none of the windows"):
        ex.run_experiment("pendulum-friction", tmp_path / "short", {"duration_s": 1.0})
    assert not (tmp_path / "short" / "metrics.json").exists()


def test_the_cli_says_each_warning_once_and_the_table_names_what_diverged(
    tmp_path, capsys, monkeypatch
):
    """The record's writer puts the diverged runs and the warnings at the end of
    table.md and the warnings in metrics.json; the command prints the table without
    them and says each once on stderr."""
    from nacjax import experiments, runs
    from nacjax.scenario.results import ProtocolResult

    run = runs.start(
        tmp_path / "r", {"s": 1}, what="experiment", finished="metrics.json", progress=False
    )
    result = ProtocolResult({"x": 1.0}, ["# t", "", "| a |"], ("w1",), ("I", "II")).write(run)
    table = (tmp_path / "r" / "table.md").read_text()
    assert "Diverged (left run.divergence_bound): I, II" in table and "Warning: w1" in table
    assert json.loads((tmp_path / "r" / "metrics.json").read_text()) == {
        "x": 1.0,
        "warnings": ["w1"],
    }
    monkeypatch.setattr(experiments, "run_experiment", lambda *a, **k: result)
    assert cli_main(["experiment", "pendulum-friction", "--out", str(tmp_path), "--quiet"]) == 0
    out, err = capsys.readouterr()
    assert "| a |" in out and "Warning:" not in out and "Diverged" not in out
    assert err.count("warning: w1") == 1 and err.count("warning: diverged: I, II") == 1
