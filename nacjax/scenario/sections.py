"""A scenario's config, one section per concern of the block diagram.

A scenario (:class:`~nacjax.scenario.scenario.Scenario`) holds ``run``,
``plant``, ``reference``, ``controller``, ``law``, ``schedule`` and ``update``;
each is one of the frozen dataclasses here, checked on its own when made
(the checks that span sections are the scenario's). A field declared with
:func:`~nacjax.scenario.common.traced` is a rollout input (a sweep batches it
into one program), declared with the leaf of the traced inputs it lives at and
whether it is tuned by gradient; the others are static (they shape the program). A field is
named by its dotted path, ``controller.lam``; see :mod:`nacjax.scenario.fields`.
"""

from __future__ import annotations

import dataclasses
import math
from typing import ClassVar

from nacjax import controllers
from nacjax.adaptation import AdaptationConfig
from nacjax.adaptation.registry import default_gain, gain_fields
from nacjax.controllers import adaptive_gains, pd_gains
from nacjax.loops.buffer import TARGETS
from nacjax.loops.slow import slow_schedule
from nacjax.loops.slow_update import PRECISIONS, SlowUpdateConfig, slow_update_gains
from nacjax.scenario.common import (
    ConfigError,
    check_multiple,
    check_order,
    check_positive,
    default_of,
    traced,
)

# each default below is read from the library's one home of it (the function or struct
# that takes the value), where the library has one


def _adaptive(name):
    return default_of(adaptive_gains, name)


def _pd(name):
    return default_of(pd_gains, name)


def _schedule(name):
    return default_of(slow_schedule, name)


def _update(name):
    return default_of(slow_update_gains, name)


@dataclasses.dataclass(frozen=True)
class RunSection:
    """``duration_s``; ``control_hz``; ``metric_hz`` (error norms use the samples at
    this rate, the paper's control rate); ``window_s`` (the tables' windows, where a
    protocol has them); ``seed`` (sensor noise); ``divergence_bound`` (rad);
    ``physics``: what steps the plant, ``'mjx'``, ``'c'`` (MuJoCo C called from the
    program, :mod:`nacjax.plants.mujoco_c`) or ``'auto'`` (``'c'`` on a CPU where it can
    step the plant: a drive needs the compiled tick; else ``'mjx'``; gradients, in
    ``tune``, always take ``'mjx'``)."""

    section: ClassVar[str] = "run"
    PHYSICS: ClassVar[tuple] = ("auto", "mjx", "c")

    duration_s: float = 10.0
    control_hz: float = 100.0
    metric_hz: float = 100.0
    window_s: float = 25.0
    seed: int = traced(0)
    divergence_bound: float = 3.0
    physics: str = "auto"

    def __post_init__(self):
        check_positive(
            self, "duration_s", "control_hz", "metric_hz", "window_s", "divergence_bound"
        )
        if self.physics not in self.PHYSICS:
            raise ConfigError(f"run.physics must be one of {self.PHYSICS}, got {self.physics!r}")
        check_multiple(self, "duration_s", 1.0 / self.control_hz, "the control period")


@dataclasses.dataclass(frozen=True)
class PlantSection:
    """What every plant has: ``model`` (an MJCF file of your own, position actuators
    on hinge joints, in place of the scenario's arm; empty: the scenario's),
    ``identified`` (an ``identified.json`` of ``nacjax identify``: its values replace
    the plant's, see :func:`nacjax.identification.params.plant_with`) and sensor noise
    (std of ``q``, ``q̇``)."""

    section: ClassVar[str] = "plant"

    model: str = ""
    identified: str = ""
    noise_q: float = traced(0.0, at="inputs.variation.noise_std_q")
    noise_qd: float = traced(0.0, at="inputs.variation.noise_std_qd")

    def __post_init__(self):
        check_positive(self, "noise_q", "noise_qd", allow_zero=True)

    # the optional parts a plant section may have, declared here for every section
    # (a subclass with them says so) rather than probed by name
    has_drive: ClassVar[bool] = False  # a ``drive`` field: the command path's model

    def payload(self) -> tuple[float, float]:
        """``(mass kg, from s)`` of the payload the protocol's numbers are told of
        (none here)."""
        return 0.0, math.inf


@dataclasses.dataclass(frozen=True)
class ReferenceSection:
    """The reference trajectory; each scenario's subclass of this has its fields."""

    section: ClassVar[str] = "reference"

    def other_seeds(self) -> tuple[int, ...]:
        """The seeds of the references a protocol also runs (none here)."""
        return ()


@dataclasses.dataclass(frozen=True)
class ControllerSection:
    """``kind`` (``'adaptive'``: eq. 6, ``'pd'``: eq. 4) and its gains: ``network`` (a
    shipped name, a checkpoint path, ``'exact'``: the plant's own model in the
    network's place, :mod:`nacjax.networks.exact`, ``'nominal-model'``: the same with
    the Christoffel ``C``, or ``'rigid-body'``: Slotine-Li's regressor), ``form`` (``'paper'``: the regressor
    at the measured state, eq. 6; ``'desired'``: along the reference), ``switching``,
    ``lam`` (Λ), ``ks`` (K_s), ``k`` and ``phi`` (switching gain and boundary layer);
    ``k1``, ``k2`` for PD. Per-joint gains take 1 value (every joint) or one per joint.
    ``supervisor``: the adaptive controller hands over to PD (and resets ``â``) once
    ``|e|`` passes ``supervisor_bound`` rad on a joint or its command sits at a limit for
    ``supervisor_limit_s`` (:mod:`nacjax.controllers.supervisor`; on by default for an
    arm of one's own)."""

    section: ClassVar[str] = "controller"

    kind: str = "adaptive"
    network: str = ""
    form: str = "paper"
    switching: str = "saturation"
    lam: tuple[float, ...] = traced((_adaptive("lam"),), at="inputs.gains.adaptive.lam", tune=True)
    ks: tuple[float, ...] = traced((_adaptive("ks"),), at="inputs.gains.adaptive.ks", tune=True)
    k: float = traced(_adaptive("k"), at="inputs.gains.adaptive.k", tune=True)
    phi: float = traced(_adaptive("phi"), at="inputs.gains.adaptive.phi", tune=True)
    k1: tuple[float, ...] = traced((_pd("k1"),), at="inputs.gains.pd.k1", tune=True)
    k2: tuple[float, ...] = traced((_pd("k2"),), at="inputs.gains.pd.k2", tune=True)
    supervisor: bool = False
    supervisor_bound: float = 0.5
    supervisor_limit_s: float = 1.0

    def __post_init__(self):
        check_positive(self, "lam", "phi", "supervisor_bound", "supervisor_limit_s")
        check_positive(self, "ks", "k", "k1", "k2", allow_zero=True)
        if self.kind not in controllers.KINDS:
            raise ConfigError(f"controller.kind must be one of {controllers.KINDS}")
        if self.switching not in controllers.SWITCHING:
            raise ConfigError(f"controller.switching must be one of {controllers.SWITCHING}")
        if self.form not in controllers.FORMS:
            raise ConfigError(f"controller.form must be one of {controllers.FORMS}")


@dataclasses.dataclass(frozen=True)
class LawSection:
    """The adaptation law of â and its gains: ``base`` (``'gradient'``: the paper's
    eq. 7; ``'covariance'``: Neural-Fly's composite law with its gain ``P`` a state;
    ``'composite_ls'``: Slotine & Li's composite law, 1989, its gain ``P`` least squares'
    with bounded-gain forgetting), ``modifications`` (comma-separated names of
    ``nacjax.adaptation.MODIFICATIONS``; ``composite`` adds the prediction error's
    gradient at a fixed gain), ``P`` (the gain, or the covariance and composite laws'
    ``P(0)``), ``sigma``, ``dead_zone`` (its width in ‖s‖, rad/s), ``radius``
    (projection), ``gamma`` (normalisation: the rate at most ``P / gamma``),
    ``composite`` (the prediction error's weight ``κ``), ``R``, ``Q``, ``forget`` (the
    covariance law's), ``composite_R``, ``lambda0`` (``λ₀``, 1/s) and ``k0`` (``k₀`` as a
    multiple of ``‖P(0)‖_F``: the composite law's), ``P_tail`` (the last ``n``
    parameters' own gain, modification ``tail_gain``), ``accel_hz`` (the filter of the
    prediction's acceleration), ``adapt_on_s`` (â adapts from then). Each gain's default
    and range are its law's declaration (:func:`nacjax.adaptation.register_law`); a law
    registered elsewhere is a ``modifications`` name, and its gains take their defaults
    unless a subclass of this section declares a field at their leaf
    (``traced(..., at="inputs.gains.adaptation.NAME")``)."""

    section: ClassVar[str] = "law"

    base: str = "gradient"
    modifications: str = ""
    P: float = traced(default_gain("P"), at="inputs.gains.adaptation.P", tune=True)
    sigma: float = traced(default_gain("sigma"), at="inputs.gains.adaptation.sigma", tune=True)
    dead_zone: float = traced(default_gain("dead_zone"), at="inputs.gains.adaptation.dead_zone")
    radius: float = traced(default_gain("radius"), at="inputs.gains.adaptation.radius")
    gamma: float = traced(default_gain("gamma"), at="inputs.gains.adaptation.gamma")
    composite: float = traced(
        default_gain("composite"), at="inputs.gains.adaptation.composite", tune=True
    )
    R: float = traced(default_gain("R"), at="inputs.gains.adaptation.R", tune=True)
    Q: float = traced(default_gain("Q"), at="inputs.gains.adaptation.Q", tune=True)
    forget: float = traced(default_gain("forget"), at="inputs.gains.adaptation.forget", tune=True)
    composite_R: float = traced(
        default_gain("composite_R"), at="inputs.gains.adaptation.composite_R", tune=True
    )
    lambda0: float = traced(
        default_gain("lambda0"), at="inputs.gains.adaptation.lambda0", tune=True
    )
    k0: float = traced(default_gain("k0"), at="inputs.gains.adaptation.k0", tune=True)
    P_tail: float = traced(default_gain("P_tail"), at="inputs.gains.adaptation.P_tail", tune=True)
    accel_hz: float = traced(default_gain("accel_hz"), at="inputs.gains.adaptation.accel_hz")
    adapt_on_s: float = traced(0.0, at="inputs.adapt_on_time")

    def __post_init__(self):
        # the gains this section holds, in the range their laws declare (a subclass
        # with a field for another registered law's gain has it checked too)
        mine = {f.name for f in dataclasses.fields(self)}
        for name, f in gain_fields().items():
            if name in mine:
                check_positive(self, name, allow_zero=not f.metadata["positive"])
        check_positive(self, "adapt_on_s", allow_zero=True, allow_inf=True)
        try:
            self.config()
        except ValueError as err:
            raise ConfigError(f"law: {err}") from None

    def config(self) -> AdaptationConfig:
        """The law's static shape: its base and modifications."""
        return AdaptationConfig(self.modification_tuple(), self.base)

    def modification_tuple(self) -> tuple[str, ...]:
        return tuple(m.strip() for m in self.modifications.split(",") if m.strip())


def first_update_time(schedule) -> float:
    """The first update's time (s) a schedule section lowers to: ``first_update_s``
    with online learning, never (``inf``) without; not before collection starts."""
    first = schedule.first_update_s if schedule.online_learning else math.inf
    return max(first, schedule.collect_on_s)


@dataclasses.dataclass(frozen=True)
class ScheduleSection:
    """When the slow loop records and updates (s): ``collect_on_s`` (the buffer
    records from then, ``buffer_s`` seconds at ``buffer_hz``), ``first_update_s`` and
    ``slow_period_s`` (regressor updates, each in effect ``latency_s`` later),
    ``block_s`` (the slow tick; event times and the latency are multiples of it);
    ``online_learning`` false is the paper's system II."""

    section: ClassVar[str] = "schedule"

    online_learning: bool = traced(True)
    collect_on_s: float = traced(_schedule("collect_on_time"), at="schedule.collect_on_time")
    # with online_learning: the first update
    first_update_s: float = traced(
        _schedule("first_update_time"), at="schedule.first_update_time", lower=first_update_time
    )
    slow_period_s: float = traced(_schedule("period"), at="schedule.period")
    latency_s: float = traced(_schedule("latency"), at="schedule.latency")
    block_s: float = 0.5
    buffer_s: float = 25.0
    buffer_hz: float = 100.0

    def __post_init__(self):
        check_positive(self, "slow_period_s", "block_s", "buffer_hz")
        check_positive(self, "latency_s", allow_zero=True)
        check_positive(self, "collect_on_s", allow_zero=True, allow_inf=True)
        for f in ("first_update_s", "slow_period_s", "latency_s"):
            check_multiple(self, f, self.block_s, "block_s")
        check_order(self, "collect_on_s", "first_update_s")
        if round(self.buffer_s * self.buffer_hz) < 8:
            raise ConfigError("schedule.buffer_s * buffer_hz must be >= 8 samples")


@dataclasses.dataclass(frozen=True)
class UpdateSection:
    """One slow update of the regressor: ``steps`` Adam steps on minibatches of
    ``batch_size`` with ``learning_rate``; ``prox`` pulls the weights towards those
    before the update, ``l2`` towards zero. ``holdout``: every ``holdout``-th second
    of the buffer is held out of training, and an update that does not lower the
    error there is rejected (0: the whole buffer judges, no worse is enough).
    ``slope_tolerance``: an update that changes the command's gain on the measured
    velocity through the network by more than this on a joint is rejected too (0: no
    such check; :class:`~nacjax.loops.slow_update.SlowUpdateConfig`). ``eval_batch``:
    the buffer's error before and after measured on so many samples at a time (0: all at
    once; a few hundred keep a large batch of rollouts within a GPU's memory).
    ``rollouts_at_once``: a batch's updates computed in groups of so many rollouts (0: the
    whole batch at once; a few thousand bound the update's memory whatever the batch).
    ``target``: what the update fits, ``'command'`` (the applied command: the paper's
    online backpropagation) or ``'adaptive'`` (the adaptive element's output ``Y â`` at
    the regressor's inputs, recorded each sample: DMRAC's targets). ``precision``: the
    update's float32 matrix products (``'highest'`` or ``'tensorfloat32'``; the fast
    loop and the physics stay in full float32)."""

    section: ClassVar[str] = "update"

    steps: int = default_of(SlowUpdateConfig, "steps")
    batch_size: int = default_of(SlowUpdateConfig, "batch_size")
    learning_rate: float = traced(
        _update("learning_rate"), at="schedule.update.learning_rate", tune=True
    )
    prox: float = traced(_update("prox"), at="schedule.update.prox", tune=True)
    l2: float = traced(_update("l2"), at="schedule.update.l2")
    holdout: int = default_of(SlowUpdateConfig, "holdout")
    slope_tolerance: float = default_of(SlowUpdateConfig, "slope_tolerance")
    eval_batch: int = default_of(SlowUpdateConfig, "eval_batch")
    rollouts_at_once: int = default_of(SlowUpdateConfig, "rollouts_at_once")
    target: str = default_of(SlowUpdateConfig, "target")
    precision: str = default_of(SlowUpdateConfig, "precision")

    def __post_init__(self):
        if self.precision not in PRECISIONS:
            raise ConfigError(
                f"update.precision must be one of {PRECISIONS}, got {self.precision!r}"
            )
        if self.target not in TARGETS:
            raise ConfigError(f"update.target must be one of {TARGETS}, got {self.target!r}")
        check_positive(self, "learning_rate")
        if not self.slope_tolerance >= 0:
            raise ConfigError(f"update.slope_tolerance must be >= 0, got {self.slope_tolerance}")
        check_positive(self, "prox", "l2", allow_zero=True)
        if min(self.steps, self.eval_batch, self.rollouts_at_once) < 0 or self.batch_size < 1:
            raise ConfigError(
                "update.steps, update.eval_batch and update.rollouts_at_once must be >= 0 and "
                "update.batch_size >= 1"
            )
        if self.holdout < 0 or self.holdout == 1:
            raise ConfigError(
                f"update.holdout must be 0 (none) or >= 2 (every holdout-th second held out), "
                f"got {self.holdout}"
            )
