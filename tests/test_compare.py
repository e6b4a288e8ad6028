"""The comparison of methods: a method and a condition of one's own added in one call
each, run beside PD over the nominal arm and the reality gap on a training and a
held-out reference, with one ILC method, on a short horizon (the committed comparison
is results/compare-baxter)."""

import json
import sys

import numpy as np
import pytest

from nacjax import compare
from nacjax.cli import main
from nacjax.experiments import run_experiment

# a method and a condition of one's own, registered from this file as a module of
# one's own would register them (``nacjax compare --plugin MODULE``)
OWN_METHOD = compare.Method(
    "paper-sigma",
    "the paper's law with a leak toward the offline output layer",
    {"law.modifications": "normalised,sigma", "law.sigma": 0.05},
    rate="law.P",
)
OWN_CONDITION = ("springs-40", {"plant.stiffness_scale": 0.6})


@pytest.fixture(scope="module")
def own_run(tmp_path_factory):
    """The method and the condition registered, and one short comparison run with them
    (shared by the tests below: one compiled program per method)."""
    compare.register_method(OWN_METHOD)
    compare.register_condition(*OWN_CONDITION)
    out = tmp_path_factory.mktemp("cmp") / "run"
    try:
        result = run_experiment(
            "baxter-compare",
            out,
            {
                "run.duration_s": 2.0,
                "run.window_s": 1.0,
                "compare.methods": "pd,paper-sigma",
                "compare.conditions": "nominal,gap,springs-40",
                "compare.unseen": "gap-7",
                "compare.ilc": "ilc-p",
                "compare.train_seeds": [301],
                "compare.heldout_seeds": [401],
                "compare.tune_budget": 2,
                "compare.tune_sweeps": 1,
            },
            progress=False,
        )
    finally:
        compare.METHODS.pop(OWN_METHOD.name)
        compare.CONDITIONS.pop(OWN_CONDITION[0])
    return out, result


def test_own_method_runs_beside_pd_and_ilc(own_run):
    out, result = own_run
    m = json.loads((out / "metrics.json").read_text())
    own = m["methods"]["paper-sigma"]
    tried = [v for b in own["tuning"]["batches"] for v in b["values"]]
    assert all(len(b["values"]) == compare.GRID_POINTS for b in own["tuning"]["batches"])
    assert own["tuned"]["law.P"] in tried
    assert own["default"]["law.P"] == pytest.approx(0.05)  # the scenario's P, the first middle
    # the budget counted: each batch 5 values x 3 conditions x 1 training reference
    assert own["train_rollouts"] == 15 * own["tuning"]["batches_used"] <= 15 * 2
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
    assert len(trials) == compare.ILC.trials("p-type") and trials[-1][0] < trials[0][0]
    table = (out / "table.md").read_text()
    assert "| paper-sigma |" in table and "| ilc-p | nominal |" in table
    assert (out / "error-gap.png").exists()
    assert not result.diverged


def test_own_condition_runs_as_its_fields_say(own_run):
    """The condition of one's own is the plant its fields make: softer springs move
    PD's error from the nominal arm's, and every method reports it like the shipped
    conditions."""
    out, _ = own_run
    m = json.loads((out / "metrics.json").read_text())
    assert m["conditions"]["springs-40"] == OWN_CONDITION[1]
    pd = m["methods"]["pd"]["conditions"]
    assert pd["springs-40"]["default"]["frobenius"] != pd["nominal"]["default"]["frobenius"]
    tuned_on = {"nominal", "gap", "springs-40"}
    for r in m["ilc"].values():
        assert set(r["conditions"]) == tuned_on
    for r in m["methods"].values():  # the unseen condition on the held-out runs alone
        assert set(r["conditions"]) == tuned_on | {"gap-7"}
    assert m["unseen"] == {"gap-7": compare.UNSEEN["gap-7"]}
    assert m["rule"]["unseen"] == ["gap-7"] and m["rule"]["conditions"] == sorted(
        tuned_on, key=["nominal", "gap", "springs-40"].index
    )
    # another draw of the gap: another arm than the nominal and the tuned-on gap
    for cond in ("nominal", "gap"):
        assert pd["gap-7"]["default"]["frobenius"] != pd[cond]["default"]["frobenius"]
    table = (out / "table.md").read_text()
    assert "## springs-40" in table and "## gap-7" in table and "Unseen" in table


def test_ilc_is_a_registered_method_of_its_own_runner():
    """One registry: the ILC methods are :class:`compare.Method` s of the ILC runner,
    named by ``compare.methods`` or ``compare.ilc``, listed by ``nacjax compare --list``."""
    from nacjax.experiments import get_config

    assert compare.METHODS["ilc-p"].runner == "ilc" and compare.METHODS["pd"].runner == "rollout"
    both = get_config("baxter-compare", {"compare.methods": "pd,ilc-gradient"})
    names = [m.name for m in both.compare.method_list()]
    assert names == ["pd", "ilc-gradient", "ilc-p"]  # compare.ilc's default adds ilc-p
    none = get_config("baxter-compare", {"compare.methods": "pd", "compare.ilc": "none"})
    assert [m.name for m in none.compare.method_list()] == ["pd"]
    with pytest.raises(ValueError, match="compare.ilc: unknown"):
        get_config("baxter-compare", {"compare.ilc": "pd"})  # not an ILC method
    with pytest.raises(ValueError, match="ILC update"):
        compare.Method("ilc-x", "an unknown update", default=0.3, ilc="x-type")


def test_plugin_registers_before_the_command_runs(tmp_path, monkeypatch, capsys):
    """``--plugin MODULE`` imports the module first: its method and condition are listed;
    a module that cannot be imported is an error of one line, not a traceback."""
    (tmp_path / "own_peer.py").write_text(
        "from nacjax import compare\n"
        'compare.register_method(compare.Method("own-peer", "a peer of one\'s own", '
        '{"law.P": 0.01}, rate="law.P"))\n'
        'compare.register_condition("own-payload", {"plant.payload_kg": 0.3})\n'
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    try:
        assert main(["compare", "--list", "--plugin", "own_peer"]) == 0
    finally:
        compare.METHODS.pop("own-peer", None)
        compare.CONDITIONS.pop("own-payload", None)
        sys.modules.pop("own_peer", None)
    listed = capsys.readouterr().out
    assert "method own-peer: a peer of one's own (tuned: law.P)" in listed
    assert "condition own-payload:" in listed and "method ilc-p:" in listed
    assert main(["compare", "--list", "--plugin", "no_such_module_here"]) == 2
    assert "--plugin no_such_module_here: cannot import it" in capsys.readouterr().err
    assert main(["experiment", "baxter-compare", "--plugin", "no_such_module_here"]) == 2


def test_the_grid_is_log_spaced_around_the_default():
    g = compare.grid(0.3)
    assert len(g) == compare.GRID_POINTS and g[compare.GRID_POINTS // 2] == pytest.approx(0.3)
    assert g[-1] / g[0] == pytest.approx(compare.GRID_SPAN)
    assert np.allclose(np.diff(np.log(g)), np.log(compare.GRID_SPAN) / (compare.GRID_POINTS - 1))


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
    from nacjax.compare import choose_rate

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


def _convex(log_min, diverge_above=None):
    """A score convex in log10 of each knob, least at ``log_min`` (knob -> log10 of
    its minimiser); values above ``diverge_above`` (knob -> value) diverge."""
    calls = []

    def evaluate(points):
        calls.append(points)
        out = []
        for p in points:
            x = sum((np.log10(p[k]) - m) ** 2 for k, m in log_min.items())
            gone = any(p[k] > v for k, v in (diverge_above or {}).items())
            out.append((1.0 + x, int(gone)))
        return out

    return evaluate, calls


def test_the_search_grows_past_an_edge_until_its_choice_is_interior():
    """The first line (0.1 … 10 around the default 1) holds the edge choice 10 of a
    score least at 1e5: the line grows upward, batch after batch of the same width, until
    the choice is interior, then the step is refined, all within the budget."""
    rule = compare.Rule(budget=8, sweeps=2)
    evaluate, calls = _convex({"law.P": 5.0})
    out = compare.search([compare.Knob("law.P", 1.0)], evaluate, rule)
    assert out["holds"] and out["status"] == {"law.P": "interior"}
    assert out["chosen"]["law.P"] == pytest.approx(1e5)
    assert all(len(p) == compare.GRID_POINTS for p in calls)  # one width: one program
    assert out["batches_used"] == len(calls) <= rule.budget
    first = out["batches"][0]["values"]
    assert max(first) == pytest.approx(10.0)  # the optimum lay outside the first line
    grown = out["batches"][1]["values"]  # the next batch continues past the top edge
    assert min(grown) > max(first)
    # the chosen value has a measured neighbour on either side on its last line
    last = [b for b in out["batches"] if b["sweep"] == out["batches"][-1]["sweep"]]
    tried = sorted(v for b in last for v in b["values"])
    assert tried[0] < out["chosen"]["law.P"] < tried[-1]


def test_the_search_is_coordinate_wise_and_avoids_diverging_values():
    """Two knobs, each least off its first line (one below, one above), values of the
    first above 0.2 diverging: each knob ends interior at its least value."""
    evaluate, calls = _convex({"a": -3.0, "b": 2.5}, diverge_above={"a": 0.2})
    knobs = [compare.Knob("a", 1.0), compare.Knob("b", 1.0, safe=1)]
    out = compare.search(knobs, evaluate, compare.Rule(budget=12, sweeps=3))
    assert out["holds"] and out["batches_used"] <= 12
    assert out["chosen"]["a"] == pytest.approx(1e-3, rel=0.2)
    assert out["chosen"]["b"] == pytest.approx(10**2.5, rel=0.2)
    # the first line of a (0.1 … 10): every value above 0.1 diverged
    assert out["batches"][0]["diverged"] == [0, 1, 1, 1, 1]


def test_the_choice_keeps_a_gain_margin_from_a_cliff():
    """A score that falls with the rate up to a cliff at 30 (above it every run ends far
    worse, none past the divergence bound): without the margin the choice is the last
    value before the cliff; with it, a factor 2 below the first value that ran away."""

    def evaluate(points):
        return [((1.0 + 1.0 / p["law.P"]) if p["law.P"] <= 30 else 100.0, 0) for p in points]

    knob = [compare.Knob("law.P", 1.0)]
    none = compare.search(knob, evaluate, compare.Rule(margin=1.0, budget=12))
    kept = compare.search(knob, evaluate, compare.Rule(budget=12))
    assert none["holds"] and kept["holds"]
    assert 20 < none["chosen"]["law.P"] <= 30  # at the cliff's foot
    runaway = min(
        v
        for b in kept["batches"]
        for v, s in zip(b["values"], b["scores"], strict=True)
        if s >= 100
    )
    assert kept["chosen"]["law.P"] <= runaway / compare.Rule().margin
    assert kept["chosen"]["law.P"] >= 5  # still the best the margin allows, near it


def test_a_choice_still_at_the_edge_after_the_cap_is_a_failure_of_the_rule():
    """A score that keeps falling (least at 1e30, beyond the growth cap): the rule says
    it failed for that knob, and the table's cell for the method says so."""
    from nacjax.compare import report

    evaluate, calls = _convex({"law.P": 30.0})
    out = compare.search([compare.Knob("law.P", 1.0)], evaluate, compare.Rule(budget=20, sweeps=1))
    assert not out["holds"] and out["failed"] == {"law.P": "at the edge (growth cap)"}
    assert len(calls) == 1 + compare.GROWTH_CAP  # the first line and its growth, then stop
    budget = compare.search(
        [compare.Knob("law.P", 1.0)], _convex({"law.P": 30.0})[0], compare.Rule(budget=2)
    )
    assert budget["failed"] == {"law.P": "at the edge (budget)"}
    row = {"tuned": out["chosen"], "tuning": out}
    assert "the rule failed: law.P at the edge (growth cap)" in report.knobs_text(row)


def test_a_flat_knob_stays_where_it_is():
    """A score flat below the default (falling by 1e-5 per decade, noise-sized): within
    the rule's tie the value nearest the line's centre is kept, interior; without a tie
    the search walks down the plateau to its growth cap and the rule fails."""

    def evaluate(points):
        x = [np.log10(p["law.P"]) for p in points]
        return [(1.0 + max(0.0, v) ** 2 + 1e-5 * v, 0) for v in x]

    knob = [compare.Knob("law.P", 1.0)]
    out = compare.search(knob, evaluate, compare.Rule(budget=12, sweeps=3))
    assert out["holds"] and out["chosen"]["law.P"] == pytest.approx(1.0)
    assert out["batches_used"] == 3  # one line per sweep, nothing grown
    walked = compare.search(knob, evaluate, compare.Rule(budget=12, sweeps=1, tie=0.0))
    assert walked["failed"] == {"law.P": "at the edge (growth cap)"}


def test_effort_by_hand():
    """The effort of a command against its reference, from their definitions: RMS of
    θ_m − θ_d, RMS of the rate (difference over dt), and the ticks at a position limit
    (the command at the range's end) or a rate limit (a step of the largest size)."""
    dt = 0.01
    ref = np.tile([0.05, -0.05], (6, 1))  # the reference, held
    cmd = np.array([[0.0, 0.0], [0.1, 0.0], [0.2, 0.05], [0.25, 0.05], [0.25, 0.05], [0.2, 0.0]])
    limits = (np.array([-1.0, -1.0]), np.array([0.25, 1.0]), np.array([0.1, 0.1]))
    e = compare.command_effort(cmd, ref, dt, limits)
    assert e["command_rms"] == pytest.approx(np.sqrt(np.sum((cmd - ref) ** 2) / 12))
    joint0 = (0.05**2 + 0.05**2 + 0.15**2 + 2 * 0.2**2 + 0.15**2) / 6
    assert e["command_rms_joint"][0] == pytest.approx(np.sqrt(joint0))
    steps = np.array([[0.1, 0], [0.1, 0.05], [0.05, 0], [0, 0], [-0.05, -0.05]]) / dt
    assert e["rate_rms"] == pytest.approx(np.sqrt(np.mean(steps**2)))
    # ticks 3, 4 at joint 0's upper limit; ticks 1, 2 moved joint 0 by its step of 0.1
    assert e["at_position_limit"] == pytest.approx(2 / 6)
    assert e["at_rate_limit"] == pytest.approx(2 / 6)
    assert e["at_limit"] == pytest.approx(4 / 6)  # the union, without a logged bit


@pytest.fixture(scope="module")
def hot_pendulum(tmp_path_factory):
    """Slotine-Li with a gain far too large for the pendulum (1e5, against a bound of
    0.5 rad): the search from it, its held-out runs and their last batch's log."""
    from nacjax.compare.run import Batches, run_method
    from nacjax.experiments import get_config

    method = compare.Method(
        "slotine-li-hot",
        "Slotine-Li with a gain far too large for the pendulum",
        dict(compare.METHODS["slotine-li"].overrides),
        rate="law.P",
        default=1e5,
    )
    config = get_config(
        "baxter-compare",
        {
            "run.duration_s": 3.0,
            "run.window_s": 1.0,
            "run.divergence_bound": 0.5,
            "compare.train_seeds": [301],
            "compare.heldout_seeds": [401],
            "compare.tune_budget": 6,
            "compare.tune_sweeps": 1,
        },
        model="assets/pendulum.xml",
        network="pendulum",
    )
    runner = Batches(config, method, ["nominal"], keep_logs=True)
    out = tmp_path_factory.mktemp("hot")
    result = run_method(config, method, ["nominal"], out, runner)
    return config, runner, result, out


def test_a_line_whose_every_value_diverges_grows_to_the_safe_side(hot_pendulum):
    """Every value of the first line (1e4 … 1e6) diverges on the training run: the line
    grows down (an adaptation gain's safe side) until a value holds and the choice is
    interior; the hand-set default's own held-out result is still reported."""
    _, _, m, out = hot_pendulum
    t = m["tuning"]
    assert t["batches"][0]["diverged"] == [1] * compare.GRID_POINTS
    assert t["holds"] and t["status"] == {"law.P": "interior"}
    assert max(t["batches"][1]["values"]) < min(t["batches"][0]["values"])
    assert m["tuned"]["law.P"] < 1e4 and m["default"]["law.P"] == pytest.approx(1e5)
    nominal = m["conditions"]["nominal"]
    assert nominal["default"]["diverged"] == [True] and nominal["tuned"]["diverged"] == [False]
    # the held-out run took its value from the tuning's output
    saved = json.loads((out / "parts" / "slotine-li-hot.tuning.json").read_text())
    assert saved["chosen"] == m["tuned"] and saved["rollouts"] == m["train_rollouts"]


def test_effort_of_a_rollout_by_hand_and_its_ticks_at_the_limit(hot_pendulum):
    """The effort the comparison reports for a held-out rollout, against numpy on that
    rollout's logged command and reference and the plant's own limits (the joint range,
    the velocity limit times dt); the hand-set gain's run hits the limits."""
    config, runner, m, _ = hot_pendulum
    logs, plant = runner.logs, config.make_plant()
    dt = 1.0 / config.run.control_hz
    lo, hi = np.asarray(plant.joint_range, np.float64).T
    step = np.asarray(plant.velocity_limit, np.float64) * dt
    for i, label in enumerate(("default", "tuned")):  # the batch: default, tuned, padding
        th = np.asarray(logs.theta_m[i], np.float64)
        ref = np.asarray(logs.q_d[i], np.float64)
        row = m["conditions"]["nominal"][label]
        assert row["command_rms"][0] == pytest.approx(np.sqrt(np.mean((th - ref) ** 2)), rel=1e-6)
        rate = np.diff(th, axis=0) / dt
        assert row["rate_rms"][0] == pytest.approx(np.sqrt(np.mean(rate**2)), rel=1e-6)
        at_pos = np.any((th <= lo + 1e-6) | (th >= hi - 1e-6), axis=1)
        at_rate = np.r_[False, np.any(np.abs(np.diff(th, axis=0)) >= step - 1e-6, axis=1)]
        assert row["at_position_limit"][0] == pytest.approx(np.mean(at_pos))
        assert row["at_rate_limit"][0] == pytest.approx(np.mean(at_rate))
        # the controller's own limit bit, logged: the union of the two
        assert row["at_limit"][0] == pytest.approx(np.mean(np.asarray(logs.saturated[i])))
        assert row["at_limit"][0] == pytest.approx(np.mean(at_pos | at_rate), abs=2 / len(th))
        if label == "default":
            assert np.sum(at_pos | at_rate) > 10  # the hot gain sits at the limits


def test_the_rule_is_written_before_any_held_out_run(own_run):
    """``rule.json`` (the rule as data, the budget in rollouts) is written before any
    method's tuning ends, and each method's held-out runs start after its tuning was
    saved, with the values saved there."""
    out, _ = own_run
    rule = json.loads((out / "rule.json").read_text())
    assert rule["rule"]["budget"] == 2 and rule["rule"]["points"] == compare.GRID_POINTS
    assert rule["budget_rollouts"] == 2 * compare.GRID_POINTS * 3 * 1
    assert rule["knobs"]["paper-sigma"][0]["field"] == "law.P"
    m = json.loads((out / "metrics.json").read_text())
    for group in ("methods", "ilc"):
        for name, r in m[group].items():
            saved = json.loads((out / "parts" / f"{name}.tuning.json").read_text())
            assert rule["written_wall"] < saved["tuned_wall"] <= r["heldout_wall"]
            assert saved["chosen"] == r["tuned"]
    assert m["rule"]["rule"] == rule["rule"]
    table = (out / "table.md").read_text()
    assert "grid's edge" not in table and "θ_m − θ_d RMS" in table
    assert "## Tuning" in table
    # effort beside error in every method's and condition's row, the ILC's too
    for group in ("methods", "ilc"):
        for r in m[group].values():
            for cond in r["conditions"].values():
                e = cond["tuned"]["effort"]
                assert e["command_rms"] > 0 and e["rate_rms"] > 0 and 0 <= e["at_limit"] <= 1


def _row(last, command_rms, diverged=None, train=None):
    n = len(last)
    x = {
        "last_window": list(last),
        "diverged": list(diverged or [False] * n),
        "effort": {"command_rms": command_rms},
    }
    r = {"conditions": {"c": {"tuned": x, "default": x}}, "tuned": {"law.P": 2.0}}
    if train is not None:  # its tuning's last line, the chosen value 2.0 scoring ``train``
        r["tuning"] = {
            "batches": [{"knob": "law.P", "values": [1.0, 2.0, 4.0], "scores": [9, train, 9]}]
        }
    return r


def test_the_verdict_names_who_is_lowest_and_the_effort_ratio_by_hand():
    """The recommended method: the candidate with the lowest training score at its tuned
    value; its verdict: lowest by the median of its held-out last windows (a diverged
    reference left out, as in the tables), its effort against the lowest adaptive row's
    (PD's not counted), each part's error as the method that lacks it against its own."""
    from nacjax.compare import verdict

    rec, other = verdict.CANDIDATES
    results = {
        "pd": _row([9.0, 9.0, 9.0], 0.10),  # lowest effort, not adaptive
        rec: _row([0.2, 0.3, 0.25], 0.42, train=0.5),
        other: _row([0.1, 0.1, 0.1], 0.40, train=0.6),  # lower held out, higher training
        "slotine-li": _row([0.5, 0.4, 0.6], 0.38),
        "rigid-friction": _row([0.3, 0.1, 0.2, 5.0], 0.37, [False, False, False, True]),
    }
    assert verdict.recommended(results) == (rec, {rec: 0.5, other: 0.6})
    v = verdict.verdict(results, ["c"])
    c = v["conditions"]["c"]
    assert v["method"] == rec and not c["is_lowest"] and c["lowest"] == other
    assert c["lowest_error"] == pytest.approx(0.1) and c["error"] == pytest.approx(0.25)
    assert c["effort_ratio"] == pytest.approx(0.42 / 0.37) and not c["effort_within"]
    # its worst reference 0.3; the lowest worst the other candidate's 0.1 (a method with
    # a diverged reference is at infinity)
    assert c["worst"] == pytest.approx(0.3) and not c["is_lowest_worst"]
    assert c["lowest_worst"] == other and c["lowest_worst_error"] == pytest.approx(0.1)
    parts = v["parts"]["c"]
    assert parts["springs, friction"] == pytest.approx(100 * (0.5 / 0.25 - 1))  # slotine-li
    # rigid-friction: median of 0.3, 0.1, 0.2 (its diverged 5.0 left out) = 0.2
    assert parts["springs"] == pytest.approx(100 * (0.2 / 0.25 - 1))
    assert parts["form"] == pytest.approx(100 * (0.1 / 0.25 - 1))
    assert not v["lowest_everywhere"] and not v["effort_within"]
    results[rec] = _row([0.05, 0.08, 0.06], 0.39, train=0.5)
    v = verdict.verdict(results, ["c"])
    assert v["lowest_everywhere"] and v["effort_within"]  # 0.39 / 0.37 = 1.054
    assert v["lowest_worst_everywhere"]  # its worst 0.08 below the other's 0.1
    results[other] = _row([0.07, 0.07, 0.07], 0.40, train=0.6)  # median 0.07 > 0.06
    v = verdict.verdict(results, ["c"])
    assert v["lowest_everywhere"] and not v["lowest_worst_everywhere"]
    assert any("yes" in line for line in verdict.lines(v))
    assert verdict.verdict({"pd": results["pd"]}, ["c"]) is None


def test_a_rerun_may_add_methods_to_the_rule_but_not_change_it(tmp_path):
    """``rule.json``: a rerun in the same folder keeps the rule; it may add a method
    (its knobs recorded with the time) or leave one out, never change a method's knobs,
    the references or the conditions."""
    from nacjax.compare.run import write_rule
    from nacjax.scenario.common import ConfigError

    base = {"rule": {"budget": 12}, "train_seeds": [301], "conditions": ["nominal"]}
    write_rule(tmp_path, {**base, "knobs": {"a": [1], "b": [2]}})
    write_rule(tmp_path, {**base, "knobs": {"a": [1]}})  # one left out
    write_rule(tmp_path, {**base, "knobs": {"a": [1], "c": [3]}})  # one added
    rule = json.loads((tmp_path / "rule.json").read_text())
    assert rule["knobs"] == {"a": [1], "b": [2], "c": [3]} and set(rule["added_wall"]) == {"c"}
    for other in (
        {**base, "knobs": {"a": [9]}},
        {**base, "train_seeds": [302], "knobs": {"a": [1]}},
        {**base, "conditions": ["gap"], "knobs": {"d": [1]}},
    ):
        with pytest.raises(ConfigError, match="another tuning rule"):
            write_rule(tmp_path, other)
