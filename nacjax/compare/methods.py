"""The comparison's methods, one registry (:data:`METHODS`) for every kind.

A **method** is a controller and its law as field values on the comparison's scenario
(the paper's controller in either form, with or without online learning, Slotine-Li
with the rigid-body regressor, its composite law, Neural-Fly's covariance law on the
paper's frozen regressor, the nominal arm's model, each basis in the paper's and the
desired form, PD), with the knobs its tuning searches
(:class:`nacjax.compare.grid.Knob`: ``rate`` names the one knob of a method that has
one); or iterative learning control on the PD loop (``ilc``: its update law,
:data:`nacjax.ilc.UPDATES`), its learning gain its one knob.

A method of one's own is one :func:`register_method` call in one module::

    from nacjax import compare
    compare.register_method(compare.Method(
        "paper-sigma", "the paper's law with a leak",
        {"law.modifications": "normalised,sigma", "law.sigma": 0.01},
        rate="law.P"))
"""

from __future__ import annotations

import dataclasses

from nacjax import ilc, networks
from nacjax.compare.grid import Knob
from nacjax.scenario.common import ConfigError
from nacjax.scenario.own_arm import RIGID_PLUS

ILC_GAIN = "ilc.gain"  # an ILC method's knob: its learning gain, not a config field


@dataclasses.dataclass(frozen=True)
class Method:
    """A method of the comparison.

    Attributes:
      name: its row in the tables.
      about: one line on what it is.
      overrides: field path -> value, on the comparison's scenario.
      rate: the one field its tuning varies, a log knob (shorthand for ``knobs``:
        ``(Knob(rate, default),)``; ``None``: see ``knobs``).
      default: the rate's hand-set value (``None``: the scenario's, after the
        overrides); an ILC method's learning gain (its knob ``ilc.gain``).
      network_for: the comparison's own network this method's was trained from (its
        ``controller.network`` then names a network of that arm); on another, the
        method is left out, and the table says so. ``None``: every arm.
      ilc: the update law (:data:`nacjax.ilc.UPDATES`) of an iterative learning
        control method, which runs on the PD loop over trials of the repeated
        reference (:func:`nacjax.compare.run.run_ilc`); ``None``: one run per
        reference (:func:`nacjax.compare.run.run_method`).
      knobs: the fields its tuning searches (:class:`~nacjax.compare.grid.Knob`; empty
        with no ``rate``: nothing to tune, as PD's gains, the paper's for every method).
    """

    name: str
    about: str
    overrides: dict = dataclasses.field(default_factory=dict)
    rate: str | None = None
    default: float | None = None
    network_for: str | None = None
    ilc: str | None = None
    knobs: tuple[Knob, ...] = ()

    def __post_init__(self):
        if self.ilc is not None:
            if self.ilc not in ilc.UPDATES:
                raise ValueError(f"{self.name}: ILC update {self.ilc!r} not in {list(ilc.UPDATES)}")
            if self.default is None or self.rate is not None or self.knobs:
                raise ValueError(f"{self.name}: an ILC method has a default gain and no rate")
            object.__setattr__(self, "knobs", (Knob(ILC_GAIN, self.default),))
        elif self.rate is not None:
            if self.knobs:
                raise ValueError(f"{self.name}: give rate or knobs, not both")
            object.__setattr__(self, "knobs", (Knob(self.rate, self.default),))
        fields = [k.field for k in self.knobs]
        if len(set(fields)) != len(fields):
            raise ValueError(f"{self.name}: a knob is given twice: {fields}")

    @property
    def runner(self) -> str:
        """``'ilc'`` (trials of the repeated reference) or ``'rollout'`` (one run)."""
        return "ilc" if self.ilc else "rollout"

    @property
    def tuned(self) -> str:
        """What its tuning searches, in words (``''``: nothing)."""
        if self.ilc:
            return "its learning gain"
        return ", ".join(k.field for k in self.knobs)

    def applies(self, config) -> bool:
        """Whether this method runs on ``config``'s arm."""
        return self.network_for is None or config.controller.network == self.network_for


METHODS: dict[str, Method] = {}


def register_method(method: Method) -> Method:
    """Make ``method`` known to the comparison (``compare.methods`` names it)."""
    if method.name in METHODS:
        raise ValueError(f"method {method.name!r} is registered already")
    METHODS[method.name] = method
    return method


_SLOTINE_LI_RATE = (Knob("law.P", 20.0),)


def _both_forms(
    name: str, network: str, what: str, modifications: str = "", knobs=_SLOTINE_LI_RATE
) -> tuple[Method, Method]:
    """``name`` (the regressor at the measured motion, the paper's form) and
    ``name-desired`` (along the reference) on ``network``, under Slotine-Li's law at its
    rate 20, as ``slotine-li`` (with ``modifications`` and ``knobs``)."""
    overrides = {"controller.network": network, "law.modifications": modifications}
    return (
        Method(
            name,
            f"{what}, at the measured motion (the paper's form)",
            overrides,
            knobs=tuple(knobs),
        ),
        Method(
            f"{name}-desired",
            f"{what}, along the reference (desired compensation)",
            {**overrides, "controller.form": "desired"},
            knobs=tuple(knobs),
        ),
    )


SHIPPED = (
    Method("pd", "the paper's PD baseline (eq. 4)", {"controller.kind": "pd"}),
    Method("paper", "the paper's controller (eq. 6-7), â adapted, Y fixed", {}, "law.P"),
    Method(
        "paper-online",
        "the paper's controller with its online backpropagation (every 20 s)",
        {"schedule.online_learning": True},
        "law.P",
    ),
    Method(
        "paper-desired",
        "the paper's controller, Y along the reference (desired compensation)",
        {"controller.form": "desired"},
        "law.P",
    ),
    Method(
        "paper-closed-loop",
        "the paper's controller with its regressor trained through the closed loop "
        "(nacjax train-closed-loop)",
        {"controller.network": "baxter-rethink-closed-loop"},
        "law.P",
        network_for="baxter-rethink",
    ),
    # DMRAC (Joshi & Chowdhary 2019): the output layer adapted in real time by the law,
    # the inner layers retrained on a buffer whose targets are the adaptive element's
    # output ``Y â`` at each sample (update.target), every 1 s on the last 5 s
    Method(
        "dmrac",
        "DMRAC: the paper's controller, its inner layers retrained every 1 s on a 5 s "
        "buffer of the adaptive element's output Y â",
        {
            "schedule.online_learning": True,
            "schedule.first_update_s": 5.0,
            "schedule.slow_period_s": 1.0,
            "schedule.buffer_s": 5.0,
            "update.steps": 20,
            "update.target": "adaptive",
        },
        "law.P",
    ),
    # Slotine-Li's laws take the torque's regressor Y_r (the command K⁻¹ Y_r â): their
    # rate 20 is the former 1e4 on K⁻¹ Y_r at Baxter's mean spring (the geometric mean
    # of 843 and 250 N·m/rad, 500), the grid around it as wide
    Method(
        "slotine-li",
        "Slotine-Li: the rigid-body regressor's 10 parameters per link adapted",
        {"controller.network": networks.RIGID_BODY, "law.modifications": ""},
        "law.P",
        default=20.0,
    ),
    # Slotine & Li 1989's knobs: P(0) (as Slotine-Li's rate), the prediction error's
    # weight κ (stable for 1/2 < κ < 2: searched on a factor of 1.2), its unit R and the
    # forgetting λ₀, which set the gain once P has settled (P(0) alone is nearly inert)
    Method(
        "slotine-li-composite",
        "Slotine-Li's composite law (tracking and prediction error, its gain least "
        "squares' with bounded-gain forgetting)",
        {
            "controller.network": networks.RIGID_BODY,
            "law.base": "composite_ls",
            "law.modifications": "",
        },
        knobs=(
            Knob("law.P", 20.0),
            Knob("law.composite_R", 1.0, safe=1),
            Knob("law.lambda0", 0.1),
            Knob("law.composite", 1.0, step=1.2),
        ),
    ),
    # Neural-Fly's four knobs, hand-set starting points of its search: P(0) and R as the
    # comparison first set them; Q (P's growth, per s) a tenth of P(0) per second and the
    # forgetting rate λ 0.1 /s (a 10 s memory, the conditions' events at 10 s)
    Method(
        "neural-fly",
        "Neural-Fly's covariance law on the paper's regressor, frozen",
        {"law.base": "covariance", "law.modifications": ""},
        knobs=(
            Knob("law.P", 1e-3),
            Knob("law.R", 1e-2, safe=1),
            Knob("law.Q", 1e-4),
            Knob("law.forget", 0.1),
        ),
    ),
    Method(
        "slotine-li-desired",
        "Slotine-Li's regressor along the reference (desired compensation)",
        {
            "controller.network": networks.RIGID_BODY,
            "law.modifications": "",
            "controller.form": "desired",
        },
        "law.P",
        default=20.0,
    ),
    # nacjax's own (compare.verdict.CANDIDATES): Slotine-Li's regressor with three more
    # columns per joint, its viscous and Coulomb friction (in units of their nominal
    # levels) and its spring's error (3 % of its known torque), all starting at 0
    # (networks.rigid_body), along the reference and at the measured motion, the spring
    # columns' gain a knob of its own (law.P_tail, modification tail_gain), from the hand-set
    # values an arm with no network runs (scenario.own_arm.RIGID_PLUS); and without the
    # springs' columns in both forms, so that each part is measured apart
    *_both_forms(
        "rigid-plus",
        networks.RIGID_BODY_PLUS,
        "nacjax's: the rigid-body regressor, each joint's friction and its spring's error adapted",
        RIGID_PLUS["law.modifications"],
        (Knob("law.P", RIGID_PLUS["law.P"]), Knob("law.P_tail", RIGID_PLUS["law.P_tail"])),
    ),
    *_both_forms(
        "rigid-friction",
        networks.RIGID_BODY_FRICTION,
        "the rigid-body regressor and each joint's friction adapted",
    ),
    # the nominal arm's model (MuJoCo's, the Christoffel C): one column, its scale
    # adapted; the exact command only where the arm is nominal, not a bound elsewhere
    Method(
        "nominal-model",
        "the nominal arm's model (Christoffel C) as a one-column regressor, its scale adapted",
        {"controller.network": networks.NOMINAL},
        "law.P",
    ),
    Method(
        "nominal-model-desired",
        "the nominal arm's model along the reference (desired compensation)",
        {"controller.network": networks.NOMINAL, "controller.form": "desired"},
        "law.P",
    ),
    # iterative learning control: P-type ``u ← Q(u − L e(· + δ))`` and steepest descent
    # ``u ← u − γ ‖Gᵀe‖² / ‖GGᵀe‖² Gᵀe`` (``Gᵀe`` by a time-reversed probe trial, exact
    # for a time-invariant ``G`` of symmetric impulse-response blocks; ``GGᵀe`` by a
    # second probe), within one budget of runs (``compare.ILC``), their gains ``L`` and
    # ``γ`` on the same grid as every method's rate. Defaults: ``γ = 1``, the exact line
    # search (Owens & Hätönen 2005; the grid 0.1-10 spans the theory's (0, 2) for a
    # linear ``G``); ``L = 0.3`` rad per rad, set by hand, not from a paper (P-type
    # theory gives a range, ``|1 − L h| < 1`` for the loop's first Markov parameter
    # ``h`` at the lead, not a value), its grid 0.03-3.
    Method("ilc-p", "P-type ILC with a zero-phase Q-filter on PD", default=0.3, ilc="p-type"),
    Method(
        "ilc-gradient",
        "gradient ILC (steepest descent, exact line search; two probe trials per update) on PD",
        default=1.0,
        ilc="gradient",
    ),
)
for _method in SHIPPED:
    register_method(_method)


def named(text: str, field: str, kind: str | None = None) -> list[Method]:
    """The methods a comma-separated ``text`` names (``field``: the config field, for
    the error); where ``kind`` is given (``'ilc'``), only methods that run so."""
    names = [m.strip() for m in text.split(",") if m.strip()]
    choices = [n for n, m in METHODS.items() if kind is None or m.runner == kind]
    unknown = [m for m in names if m not in choices]
    if unknown:
        raise ConfigError(f"{field}: unknown {unknown}; choose from {choices}")
    return [METHODS[m] for m in names]
