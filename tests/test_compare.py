"""The comparison of methods: a method of one's own added in one call, run beside PD
over two conditions on a training and a held-out reference, with one ILC method, on
a short horizon (the committed comparison is results/compare-baxter)."""

import json

import pytest

from nacjax.experiments import compare, run_experiment


@pytest.fixture
def own_method():
    method = compare.Method(
        "paper-sigma",
        "the paper's law with a leak toward the offline output layer",
        {"law.modifications": "normalised,sigma", "law.sigma": 0.05},
        rate="law.P",
    )
    compare.register_method(method)
    yield method
    compare.METHODS.pop(method.name)


def test_own_method_runs_beside_pd_and_ilc(own_method, tmp_path):
    out = tmp_path / "cmp"
    result = run_experiment(
        "baxter-compare",
        out,
        {
            "run.duration_s": 2.0,
            "run.window_s": 1.0,
            "compare.methods": "pd,paper-sigma",
            "compare.conditions": "nominal,gap",
            "compare.ilc": "ilc-p",
            "compare.train_seeds": [301],
            "compare.heldout_seeds": [401],
        },
        progress=False,
    )
    m = json.loads((out / "metrics.json").read_text())
    own = m["methods"]["paper-sigma"]
    assert len(own["grid"]) == compare.GRID_POINTS and own["tuned"] in own["grid"]
    assert own["default"] == pytest.approx(0.05)  # the scenario's P, the grid's middle
    pd = m["methods"]["pd"]["conditions"]
    # the reality gap moves the arm: PD's error differs between the conditions
    assert pd["gap"]["default"]["frobenius"] != pd["nominal"]["default"]["frobenius"]
    # the adaptive method beats PD on the held-out reference in both conditions
    for cond in ("nominal", "gap"):
        assert (
            own["conditions"][cond]["tuned"]["frobenius"][0] < pd[cond]["default"]["frobenius"][0]
        )
    # ILC learns over its trials on the repeated reference
    trials = m["ilc"]["ilc-p"]["conditions"]["nominal"]["tuned"]["per_trial"]
    assert len(trials) == compare.ILC_TRIALS and trials[-1][0] < trials[0][0]
    table = (out / "table.md").read_text()
    assert "| paper-sigma |" in table and "| ilc-p | nominal |" in table
    assert (out / "error-gap.png").exists()
    assert not result.diverged


def test_unknown_names_are_refused():
    with pytest.raises(ValueError, match="compare.methods: unknown"):
        run_experiment("baxter-compare", None, {"compare.methods": "pid"}, progress=False)
    with pytest.raises(ValueError, match="must not share"):
        run_experiment(
            "baxter-compare",
            None,
            {"compare.train_seeds": [401], "compare.heldout_seeds": [401]},
            progress=False,
        )


def test_a_method_trained_from_another_arms_network_is_left_out():
    from nacjax.experiments import get_config, with_overrides

    method = compare.METHODS["paper-closed-loop"]
    config = get_config("baxter-compare")
    assert method.applies(config)
    assert not method.applies(with_overrides(config, {"controller.network": "servo-arm"}))


def test_a_rate_that_diverges_on_a_training_run_is_not_chosen():
    """The rule the comparison tunes by: the lowest median error among the values with
    no diverged training run, whatever the median of the others' runs says."""
    from nacjax.experiments.compare import choose_rate

    runs = {
        0.1: [(2.0, False), (2.2, False), (2.1, False)],
        0.3: [(1.5, False), (1.7, False), (1.6, False)],
        1.0: [(0.9, False), (1.0, False), (80.0, True)],  # lowest median of the rest
    }
    chosen, scores, diverged = choose_rate([0.1, 0.3, 1.0], runs)
    assert chosen == 0.3
    assert scores[1.0] == pytest.approx(0.95) and diverged == {0.1: 0, 0.3: 0, 1.0: 1}
    every = {v: [(1.0, True)] for v in (0.1, 0.3, 1.0)}
    assert choose_rate([0.1, 0.3, 1.0], every)[0] == 0.3  # none eligible: the middle


def test_a_grid_whose_every_rate_diverges_moves_down(tmp_path):
    """Every value around a method's hand-set rate diverging on a training run (here
    Slotine-Li's adaptation gain, 100 times too large for the pendulum, against a bound
    of 0.5 rad) moves the grid down by its span: the rate is chosen where it holds, the
    hand-set default's own results are still reported, and the table says so."""
    method = compare.Method(
        "slotine-li-hot",
        "Slotine-Li with a gain far too large for the pendulum",
        dict(compare.METHODS["slotine-li"].overrides),
        rate="law.P",
        default=1e5,
    )
    compare.register_method(method)
    try:
        out = tmp_path / "cmp"
        run_experiment(
            "baxter-compare",
            out,
            {
                "run.duration_s": 3.0,
                "run.window_s": 1.0,
                "run.divergence_bound": 0.5,
                "compare.methods": "slotine-li-hot",
                "compare.conditions": "nominal",
                "compare.ilc": "none",
                "compare.train_seeds": [301],
                "compare.heldout_seeds": [401],
            },
            progress=False,
            model="assets/pendulum.xml",
            network="pendulum",
        )
    finally:
        compare.METHODS.pop(method.name)
    m = json.loads((out / "metrics.json").read_text())["methods"]["slotine-li-hot"]
    assert m["grid_shifts"] >= 1 and m["default"] == pytest.approx(1e5)
    assert max(m["grid"]) == pytest.approx(1e6 / compare.GRID_SPAN ** m["grid_shifts"])
    assert m["tuned"] in m["grid"] and m["train_diverged"][m["grid"].index(m["tuned"])] == 0
    nominal = m["conditions"]["nominal"]
    assert nominal["default"]["diverged"] == [True] and nominal["tuned"]["diverged"] == [False]
    assert "grid moved down" in (out / "table.md").read_text()
