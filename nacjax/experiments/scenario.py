"""The scenario base: fields every paper scenario has, and how they become a program.

Subclasses set ``name``, their own fields (traced ones, rollout inputs a sweep
can batch, declared with :func:`~nacjax.experiments.common.traced`) and the plant,
network and reference; this class turns the common fields into
the controller, the loop and online-learning configs and the traced inputs.
"""

from __future__ import annotations

import dataclasses
import math
from typing import ClassVar

import numpy as np

from nacjax import controllers, plants
from nacjax.adaptation import AdaptationConfig, adaptation_gains
from nacjax.experiments.common import (
    ConfigError,
    check_multiple,
    check_order,
    check_positive,
    load_network,
    per_joint,
    traced,
)
from nacjax.loops.fast import LoopConfig, make_inputs
from nacjax.loops.slow import (
    OnlineConfig,
    OnlineSchedule,
    ScheduleTicks,
    online_schedule,
    schedule_ticks,
    update_due,
)
from nacjax.loops.slow_update import SlowUpdateConfig


@dataclasses.dataclass(frozen=True)
class Scenario:
    """Fields common to the paper's scenarios (subclasses give the paper's values).

    Controller: ``controller`` (``'adaptive'`` or ``'pd'``), ``switching``,
    ``lam`` (Λ), ``ks`` (K_s), ``k`` and ``phi`` (switching gain and boundary
    layer), ``P``; ``k1``, ``k2`` for the PD baseline; ``modifications`` of the
    adaptation law (comma-separated names of ``nacjax.adaptation.MODIFICATIONS``)
    with ``sigma``, ``dead_zone`` (its width in ‖s‖, rad/s) and ``radius``.

    Events (s): ``adapt_on_s`` (â adapts from then), ``collect_on_s`` (buffer
    records), ``first_update_s`` and ``slow_period_s`` (regressor updates, each
    taking effect ``latency_s`` later); ``online_learning`` false is system II.

    Slow update: ``update_steps``, ``batch_size``, ``learning_rate``, ``prox``,
    ``l2``, ``buffer_s`` (seconds of data kept, recorded at ``buffer_hz``),
    ``block_s`` (the slow tick; event times are multiples of it).

    Run: ``duration_s``, ``control_hz``, ``metric_hz`` (error norms use the
    samples at this rate, the paper's control rate), ``noise_q``/``noise_qd``
    (sensor noise std), ``seed``, ``divergence_bound`` (rad).
    """

    name: ClassVar[str] = ""
    learning: ClassVar[bool] = True

    duration_s: float = 10.0
    control_hz: float = 100.0
    metric_hz: float = 100.0
    network: str = ""
    controller: str = "adaptive"
    switching: str = "saturation"
    lam: tuple[float, ...] = traced((1.0,))
    ks: tuple[float, ...] = traced((0.1,))
    k: float = traced(0.0)
    phi: float = traced(0.05)
    P: float = traced(0.05)
    k1: float = traced(0.2)
    k2: float = traced(0.1)
    modifications: str = ""
    sigma: float = traced(0.0)
    dead_zone: float = traced(0.0)
    radius: float = traced(1e3)
    online_learning: bool = traced(True)
    adapt_on_s: float = traced(0.0)
    collect_on_s: float = traced(0.0)
    first_update_s: float = traced(math.inf)
    slow_period_s: float = traced(25.0)
    latency_s: float = traced(0.0)
    update_steps: int = 50
    batch_size: int = 256
    learning_rate: float = traced(1e-3)
    prox: float = traced(1e-3)
    l2: float = traced(0.0)
    buffer_s: float = 25.0
    buffer_hz: float = 100.0
    block_s: float = 0.5
    noise_q: float = traced(0.0)
    noise_qd: float = traced(0.0)
    seed: int = traced(0)
    divergence_bound: float = 3.0

    def __post_init__(self):
        self.validate()

    # ---- checks -----------------------------------------------------------------
    def validate(self):
        check_positive(self, "duration_s", "control_hz", "metric_hz", "phi", "P", "radius")
        check_positive(self, "buffer_hz", "block_s", "slow_period_s", "learning_rate")
        check_positive(self, "divergence_bound")
        check_positive(self, "lam")
        check_positive(self, "ks", "k", "k1", "k2", "sigma", "prox", "l2", allow_zero=True)
        check_positive(self, "dead_zone", allow_zero=True)
        check_positive(self, "noise_q", "noise_qd", "latency_s", allow_zero=True)
        check_positive(self, "adapt_on_s", "collect_on_s", allow_zero=True, allow_inf=True)
        if self.controller not in controllers.KINDS:
            raise ConfigError(f"{self.name}: controller must be one of {controllers.KINDS}")
        if self.switching not in controllers.SWITCHING:
            raise ConfigError(f"{self.name}: switching must be one of {controllers.SWITCHING}")
        AdaptationConfig(self.modification_tuple())
        if self.update_steps < 0 or self.batch_size < 1:
            raise ConfigError(f"{self.name}: update_steps must be >= 0 and batch_size >= 1")
        dt = 1.0 / self.control_hz
        for f in ("duration_s", "block_s"):
            check_multiple(self, f, dt, "the control period")
        stride = self.control_hz / self.buffer_hz
        if abs(stride - round(stride)) > 1e-6:
            raise ConfigError(f"{self.name}: control_hz must be a multiple of buffer_hz")
        check_multiple(self, "duration_s", self.block_s, "block_s")
        for f in ("first_update_s", "slow_period_s"):
            check_multiple(self, f, self.block_s, "block_s")
        check_order(self, "collect_on_s", "first_update_s")
        if round(self.buffer_s * self.buffer_hz) < 8:
            raise ConfigError(f"{self.name}: buffer_s * buffer_hz must be >= 8 samples")

    def modification_tuple(self) -> tuple[str, ...]:
        return tuple(m.strip() for m in self.modifications.split(",") if m.strip())

    # ---- what subclasses provide ---------------------------------------------------
    def make_plant(self) -> plants.Plant:
        raise NotImplementedError

    def reference(self, plant):
        raise NotImplementedError

    def variation(self, plant) -> plants.Variation:
        return plants.nominal(plant, noise_std_q=self.noise_q, noise_std_qd=self.noise_qd)

    def initial_position(self, plant, reference):
        return reference(0.0).q

    # ---- derived ----------------------------------------------------------------------
    @property
    def n_ticks(self) -> int:
        return round(self.duration_s * self.control_hz)

    def loop(self) -> LoopConfig:
        return LoopConfig(n_ticks=self.n_ticks)

    def online(self) -> OnlineConfig:
        return OnlineConfig(
            block_ticks=round(self.block_s * self.control_hz),
            buffer_capacity=round(self.buffer_s * self.buffer_hz),
            buffer_stride=round(self.control_hz / self.buffer_hz),
            update=SlowUpdateConfig(steps=self.update_steps, batch_size=self.batch_size),
        )

    def network_and_params(self):
        return load_network(self.network) if self.controller == "adaptive" else (None, None)

    def make_controller(self, plant):
        net, _ = self.network_and_params()
        return controllers.make_controller(
            net,
            kind=self.controller,
            switching=self.switching,
            adaptation=AdaptationConfig(self.modification_tuple()),
            plant=plant,
        )

    def gains(self, n: int) -> controllers.Gains:
        return controllers.Gains(
            pd=controllers.pd_gains(n, self.k1, self.k2),
            adaptive=controllers.adaptive_gains(
                n,
                lam=per_joint(self, "lam", n),
                ks=per_joint(self, "ks", n),
                k=self.k,
                phi=self.phi,
            ),
            adaptation=adaptation_gains(
                P=self.P, sigma=self.sigma, dead_zone=self.dead_zone, radius=self.radius
            ),
        )

    def traced_inputs(self, plant):
        """``(RolloutInputs, OnlineSchedule)`` of this config (one rollout)."""
        _, params = self.network_and_params()
        ref = self.reference(plant)
        inputs = make_inputs(
            plant,
            ref,
            self.gains(plant.n_joints),
            variation=self.variation(plant),
            net=params,
            adapt_on_time=self.adapt_on_s,
            q0=self.initial_position(plant, ref),
            seed=self.seed,
        )
        return inputs, self.schedule()

    def schedule(self) -> OnlineSchedule:
        """When the slow loop collects and updates (no update without online learning)."""
        first = self.first_update_s if self.online_learning else math.inf
        return online_schedule(
            collect_on_time=self.collect_on_s,
            first_update_time=max(first, self.collect_on_s),
            period=self.slow_period_s,
            latency=self.latency_s,
            learning_rate=self.learning_rate,
            prox=self.prox,
            l2=self.l2,
        )

    def update_ticks(self) -> np.ndarray:
        """The ticks at which slow updates start (block ends before the run's end)."""
        ticks = schedule_ticks(self.schedule(), 1.0 / self.control_hz)
        ticks = ScheduleTicks(*(np.asarray(x) for x in ticks))
        bt = self.online().block_ticks
        ends = np.arange(bt, self.n_ticks, bt)
        return ends[update_due(ticks, ends)]

    def metric_stride(self) -> int:
        s = self.control_hz / self.metric_hz
        if abs(s - round(s)) > 1e-6 or s < 1:
            raise ConfigError(f"{self.name}: control_hz must be a multiple of metric_hz")
        return round(s)

    def samples(self, t, e):
        """The log's ``(t, e)`` at the metric rate (every ``metric_stride``-th tick)."""
        k = self.metric_stride()
        return np.asarray(t)[::k], np.asarray(e, dtype=np.float64)[::k]
