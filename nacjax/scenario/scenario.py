"""The scenario base: its sections, and how they become a program.

Subclasses set ``name``, the defaults of their sections (their own plant and
reference sections among them) and how the plant, reference and variation are
made; this class turns the sections into the controller, the loop and slow-loop
configs and the traced inputs.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from typing import ClassVar

import jax
import numpy as np

from nacjax import controllers, networks, plants, references
from nacjax.adaptation import adaptation_gains, sampled
from nacjax.identification import params as identification
from nacjax.loops.fast import LoopConfig, make_inputs
from nacjax.loops.slow import (
    ScheduleTicks,
    SlowConfig,
    SlowSchedule,
    schedule_ticks,
    slow_schedule,
    update_due,
)
from nacjax.loops.slow_update import SlowUpdateConfig
from nacjax.plants import mujoco_c
from nacjax.scenario import rate_check
from nacjax.scenario.common import ConfigError, check_multiple, load_network, per_joint
from nacjax.scenario.fields import with_overrides
from nacjax.scenario.sections import (
    ControllerSection,
    LawSection,
    PlantSection,
    ReferenceSection,
    RunSection,
    ScheduleSection,
    UpdateSection,
)


def physics_for(physics: str, plant, gapped: bool = False) -> str:
    """``run.physics`` resolved for ``plant``: ``'auto'`` is MuJoCo C (``'c'``) on a CPU
    (the faster path there) where it can step the plant (a drive needs the compiled
    tick; a reality gap, ``gapped``, MJX), else ``'mjx'``."""
    if physics != "auto":
        return physics
    if jax.default_backend() != "cpu" or gapped:
        return "mjx"
    return "c" if plant.drive is None or mujoco_c.runs_drive() else "mjx"


@dataclasses.dataclass(frozen=True)
class Scenario:
    """A scenario: one section per concern (subclasses give the paper's values).

    ``run`` (horizon, rates, seed), ``plant`` (its variations: friction, payload,
    sensor noise), ``reference`` (the trajectory), ``controller`` (eq. 4 or 6 and
    its gains), ``law`` (the adaptation of â and its gains), ``schedule`` (when the
    slow loop records and updates), ``update`` (one slow update). See
    :mod:`nacjax.scenario.sections` for the fields of each.
    """

    name: ClassVar[str] = ""
    slow_loop: ClassVar[bool] = True
    # a variant's scenario and the values it changes (:func:`variant`)
    base: ClassVar[str | None] = None
    overrides: ClassVar[dict] = {}
    # flat names of earlier versions -> paths (``config.json`` files recorded then)
    renamed: ClassVar[dict] = {"controller": "controller.kind", "update_steps": "update.steps"}

    # The sections whose traced fields each part of a rollout's traced inputs reads
    # (static fields hold one value across a batch): ``batch_inputs`` builds a part
    # once per distinct value of its sections, not once per rollout. A subclass whose
    # part reads another section names it here.
    input_reads: ClassVar[dict] = {
        "reference": ("reference",),
        "variation": ("plant",),
        "gains": ("controller", "law"),
        "schedule": ("schedule", "update"),
    }

    run: RunSection = RunSection()
    plant: PlantSection = PlantSection()
    reference: ReferenceSection = ReferenceSection()
    controller: ControllerSection = ControllerSection()
    law: LawSection = LawSection()
    schedule: ScheduleSection = ScheduleSection()
    update: UpdateSection = UpdateSection()

    def __post_init__(self):
        self.validate()

    # ---- checks across sections -----------------------------------------------------
    def validate(self):
        run, sched = self.run, self.schedule
        check_multiple(sched, "block_s", 1.0 / run.control_hz, "the control period")
        check_multiple(run, "duration_s", sched.block_s, "schedule.block_s")
        stride = run.control_hz / sched.buffer_hz
        if abs(stride - round(stride)) > 1e-6:
            raise ConfigError(
                f"{self.name}: run.control_hz must be a multiple of schedule.buffer_hz"
            )

    # ---- what subclasses provide ---------------------------------------------------
    def shipped_plant(self) -> plants.Plant:
        """The scenario's own arm (used where ``plant.model`` is empty)."""
        raise NotImplementedError

    def make_reference(self, plant):
        raise NotImplementedError

    def variation(self, plant) -> plants.Variation:
        return plants.nominal(
            plant, noise_std_q=self.plant.noise_q, noise_std_qd=self.plant.noise_qd
        )

    def initial_position(self, plant, reference):
        """Where the arm starts: the reference at ``t = 0`` (a reference with leading
        axes gives positions with the same axes)."""
        return references.initial_position(reference)

    def static_extras(self) -> tuple:
        """``((name, value), ...)``: what this config derives from traced fields that
        changes the program's shape (here, whether the plant carries a reality gap), so
        that configs differing in it do not share a program."""
        gapped = getattr(self.plant, "gapped", None)
        return () if gapped is None else (("plant.gapped", bool(gapped)),)

    def windows(self) -> list[list[float]]:
        """The ``[start, end]`` (s) of the windows the protocol's tables report (here the
        whole run; the two-systems scenarios cut it into their windows)."""
        return [[0.0, self.run.duration_s]]

    def events(self) -> dict[str, float]:
        """``{path: time}`` of the scenario's events (s), for the warning when one falls
        after the end; subclasses add their own (a payload, a friction change)."""
        ev = {"law.adapt_on_s": self.law.adapt_on_s}
        if self.slow_loop and self.schedule.online_learning:
            ev["schedule.first_update_s"] = self.schedule.first_update_s
        return ev

    # ---- a model of your own, and the checks before anything compiles ----------------
    def on_model(self, path):
        """This scenario on an MJCF of your own: ``plant.model = path``, the ideal drive
        where the scenario has a drive, and gains for its joints. A per-joint gain (the
        paper's seven for Baxter) becomes its median on every joint, whatever this arm's
        joint count; then the velocity gains (PD's ``k2``, the adaptive ``ks``) are
        capped per joint at half the gain at which the sampled loop goes unstable with
        the scenario's ``Λ`` (:mod:`nacjax.scenario.rate_check`: a light link on a stiff
        spring at 100 Hz cannot take the paper's K₂ = 0.1; a servo's damping raises the
        bound). An arm with a lightly damped joint mode runs the desired-compensation
        form (:data:`~nacjax.scenario.rate_check.LIGHT_DAMPING`), and the supervisor is
        on (``controller.supervisor``: PD takes over before the adaptive controller runs
        away). ``--set`` after this sets any of them."""
        dt = 1.0 / self.run.control_hz
        own = plants.load_plant(path, control_dt=dt)
        n = own.n_joints
        loops = plants.joint_loops(own)
        lam = np.asarray(self.controller.lam, np.float64)
        lam = np.median(lam)  # as the gains below: the median on every joint
        caps = {"ks": 0.5 * sampled.largest_feedback_gain(loops, dt, lam)}
        k2 = np.median(self.controller.k2)
        if k2 > 0:
            pd_lam = np.median(self.controller.k1) / k2
            caps["k2"] = 0.5 * sampled.largest_feedback_gain(loops, dt, pd_lam)
        overrides = {"plant.model": str(path), "controller.supervisor": True}
        if self.plant.has_drive:
            overrides["plant.drive"] = "ideal"
        if self.controller.form == "paper" and rate_check.lightly_damped(own):
            overrides["controller.form"] = "desired"
        for f in ("lam", "ks", "k1", "k2"):
            # per-joint values are the scenario arm's joints': their median on every joint
            # of this one, whatever its joint count (Baxter's seven are not a 7-DOF arm's)
            v = np.asarray(getattr(self.controller, f), np.float64)
            v = np.full(n, np.median(v))
            if f in caps:
                v = np.minimum(v, caps[f])
            overrides[f"controller.{f}"] = tuple(float(x) for x in v)
        return with_overrides(self, overrides)

    def preflight(self):
        """Build the plant, controller and one rollout's inputs, and check that they fit
        together (network and plant, reference and joint range, payload and model), so
        that a bad combination is one message before anything compiles. Returns the plant."""
        plant = self.make_plant()
        self.make_controller(plant)
        rate_check.check(self, plant)
        try:
            self.traced_inputs(plant)
        except ValueError as err:
            if "no payload body" in str(err):
                raise ConfigError(
                    f"{self.name}: {plant.path} has no body named 'payload' for plant.payload_kg"
                    f' = {self.plant.payload_kg}: add <body name="payload" pos="…"/> at the'
                    " tip of the last link, or run without one: --set plant.payload_kg=0"
                ) from None
            raise
        ref = self.make_reference(plant)
        t = np.arange(0.0, self.run.duration_s, 1.0 / self.run.metric_hz)
        q = np.asarray(references.at_times(ref, t).q)
        lo, hi = np.asarray(plant.joint_range).T
        outside = np.flatnonzero(((q < lo - 1e-6) | (q > hi + 1e-6)).any(0))
        if outside.size:
            names = ", ".join(plant.joint_names[j] for j in outside)
            raise ConfigError(
                f"{self.name}: the reference leaves the joint range of {names} "
                f"({plant.path}); choose a smaller reference (reference.*)"
            )
        return plant

    def warnings(self) -> list[str]:
        """What makes a run's numbers mean less than they seem (an event after the end)."""
        end = self.run.duration_s
        return [
            f"{path} = {t:g} s is not before the end (run.duration_s = {end:g} s): "
            "that event never happens in this run"
            for path, t in self.events().items()
            if math.isfinite(t) and t >= end
        ]

    # ---- derived ----------------------------------------------------------------------
    def make_plant(self) -> plants.Plant:
        """The plant at the control rate: ``plant.model`` if given, else the scenario's,
        with the values of ``plant.identified`` where given, stepped by ``run.physics``."""
        if not self.plant.model:
            plant = self.shipped_plant()
        else:
            plant = plants.load_plant(self.plant.model, control_dt=1.0 / self.run.control_hz)
        plant = identification.plant_with(plant, self._identified(plant))
        try:
            gapped = getattr(self.plant, "gapped", False)
            physics = physics_for(self.run.physics, plant, gapped)
            if gapped and physics == "c":
                raise ValueError(
                    "the MuJoCo C path does not run a reality gap (plant.gap): "
                    "--set run.physics=mjx (or auto)"
                )
            return plants.with_physics(plant, physics)
        except ValueError as err:
            raise ConfigError(f"{self.name}: run.physics: {err}") from None

    def identified_variation(self, plant) -> plants.Variation:
        """The scenario's variation, with ``plant.identified``'s friction (on a plant
        without a drive) and payload on top."""
        return identification.variation_with(plant, self.variation(plant), self._identified(plant))

    def _identified(self, plant) -> dict:
        if not self.plant.identified:
            return {}
        try:
            return identification.load_identified(self.plant.identified, plant)
        except ValueError as err:
            raise ConfigError(f"plant.identified: {err}") from None

    @property
    def n_ticks(self) -> int:
        return round(self.run.duration_s * self.run.control_hz)

    def loop(self) -> LoopConfig:
        return LoopConfig(n_ticks=self.n_ticks)

    def slow(self) -> SlowConfig:
        sched, hz = self.schedule, self.run.control_hz
        capacity = round(sched.buffer_s * sched.buffer_hz)
        # held-out stretches of one second, shorter where the buffer holds fewer than
        # two of each cycle
        chunk = round(sched.buffer_hz)
        if self.update.holdout:
            chunk = max(1, min(chunk, capacity // (2 * self.update.holdout)))
        return SlowConfig(
            block_ticks=round(sched.block_s * hz),
            buffer_capacity=capacity,
            buffer_stride=round(hz / sched.buffer_hz),
            update=SlowUpdateConfig(
                steps=self.update.steps,
                batch_size=self.update.batch_size,
                holdout=self.update.holdout,
                chunk=chunk,
                slope_tolerance=self.update.slope_tolerance,
            ),
        )

    def network_and_params(self, plant=None):
        """``(network, params)`` of the adaptive controller (``None, None`` for PD):
        ``controller.network`` loaded, or for ``'exact'`` the exact model of ``plant``
        (default: :meth:`make_plant`)."""
        c = self.controller
        if c.kind != "adaptive":
            return None, None
        if c.network == networks.EXACT:
            return networks.exact_model(self.make_plant() if plant is None else plant)
        if c.network == networks.RIGID_BODY:
            try:
                return networks.rigid_body_model(self.make_plant() if plant is None else plant)
            except ValueError as err:
                raise ConfigError(f"{self.name}: controller.network: {err}") from None
        if not c.network:
            raise ConfigError(
                f"{self.name}: the adaptive controller needs controller.network (--network: "
                "a checkpoint of nacjax train --model MODEL)"
            )
        return load_network(c.network)

    def make_controller(self, plant):
        net, _ = self.network_and_params(plant)
        n_net = getattr(getattr(net, "config", None), "n_joints", None)  # None: a custom one
        if n_net is not None and n_net != plant.n_joints:
            raise ConfigError(
                f"{self.name}: network {self.controller.network!r} is for "
                f"{n_net} joint(s), the plant {plant.path} has {plant.n_joints}; "
                f"train one for it: nacjax train --model {plant.path} --out DIR, then "
                "--network DIR"
            )
        return controllers.make_controller(
            net,
            kind=self.controller.kind,
            switching=self.controller.switching,
            adaptation=self.law.config(),
            plant=plant,
            form=self.controller.form,
            supervisor=self.supervisor(),
        )

    def supervisor(self) -> tuple[float, int] | None:
        """``(error_bound, limit_ticks)`` of the supervisor, or ``None`` (off)."""
        c = self.controller
        if not c.supervisor:
            return None
        return c.supervisor_bound, max(1, round(c.supervisor_limit_s * self.run.control_hz))

    def gains(self, n: int) -> controllers.Gains:
        c, law = self.controller, self.law
        return controllers.Gains(
            pd=controllers.pd_gains(n, per_joint(c, "k1", n), per_joint(c, "k2", n)),
            adaptive=controllers.adaptive_gains(
                n, lam=per_joint(c, "lam", n), ks=per_joint(c, "ks", n), k=c.k, phi=c.phi
            ),
            adaptation=adaptation_gains(
                P=law.P,
                sigma=law.sigma,
                dead_zone=law.dead_zone,
                radius=law.radius,
                gamma=law.gamma,
                composite=law.composite,
                R=law.R,
                Q=law.Q,
                forget=law.forget,
                accel_hz=law.accel_hz,
            ),
        )

    def traced_inputs(self, plant):
        """``(RolloutInputs, SlowSchedule)`` of this config (one rollout)."""
        _, params = self.network_and_params(plant)
        (ref, q0), variation, (gains, adapt_on) = (
            self.input_part(part, plant) for part in ("reference", "variation", "gains")
        )
        inputs = make_inputs(
            plant,
            ref,
            gains,
            variation=variation,
            net=params,
            adapt_on_time=adapt_on,
            q0=q0,
            seed=self.run.seed,
        )
        return inputs, self.input_part("schedule", plant)

    def input_part(self, part: str, plant):
        """One part of this config's traced inputs (``input_reads`` names them):
        ``reference``: the reference and the initial position; ``variation``;
        ``gains``: the gains and the time adaptation starts; ``schedule``: the slow
        loop's. The network's weights (static fields) and the noise key (``run.seed``)
        are the rest."""
        if part == "reference":
            ref = self.make_reference(plant)
            return ref, self.initial_position(plant, ref)
        if part == "variation":
            return self.identified_variation(plant)
        if part == "gains":
            return self.gains(plant.n_joints), self.law.adapt_on_s
        if part == "schedule":
            return self.slow_schedule()
        raise ValueError(f"no input part {part!r}: {', '.join(self.input_reads)}")

    def input_parts(self, part: str, configs: list, plant):
        """:meth:`input_part` of each of ``configs`` (configs of one program), stacked on a
        leading axis (NumPy). Here one config after another; a scenario that can build a
        part for many configs at once (its references) does so."""
        values = [c.input_part(part, plant) for c in configs]
        return jax.tree_util.tree_map(lambda *xs: np.stack([np.asarray(x) for x in xs]), *values)

    def slow_schedule(self) -> SlowSchedule:
        """When the slow loop collects and updates (no update without online learning)."""
        sched, upd = self.schedule, self.update
        first = sched.first_update_s if sched.online_learning else math.inf
        return slow_schedule(
            collect_on_time=sched.collect_on_s,
            first_update_time=max(first, sched.collect_on_s),
            period=sched.slow_period_s,
            latency=sched.latency_s,
            learning_rate=upd.learning_rate,
            prox=upd.prox,
            l2=upd.l2,
        )

    def update_ticks(self) -> np.ndarray:
        """The ticks at which slow updates start (block ends before the run's end)."""
        ticks = schedule_ticks(self.slow_schedule(), 1.0 / self.run.control_hz)
        ticks = ScheduleTicks(*(np.asarray(x) for x in ticks))
        bt = self.slow().block_ticks
        ends = np.arange(bt, self.n_ticks, bt)
        return ends[update_due(ticks, ends)]

    def metric_stride(self) -> int:
        s = self.run.control_hz / self.run.metric_hz
        if abs(s - round(s)) > 1e-6 or s < 1:
            raise ConfigError(f"{self.name}: run.control_hz must be a multiple of run.metric_hz")
        return round(s)

    def samples(self, t, e):
        """The log's ``(t, e)`` at the metric rate (every ``metric_stride``-th tick)."""
        k = self.metric_stride()
        return np.asarray(t)[::k], np.asarray(e, dtype=np.float64)[::k]


def variant(
    base: type[Scenario], name: str, overrides: dict, doc: str, module: str | None = None
) -> type[Scenario]:
    """Scenario ``name``: ``base`` with the section defaults of ``overrides`` (field path
    -> value, as ``--set`` takes them), described by ``doc``. Its ``base`` and
    ``overrides`` stay on the class, so a variant is its base and a few values.
    ``module``: where the class is bound to its name (default: the caller's), so a
    config of it pickles (the real-time runner's processes take one)."""
    if module is None:
        module = sys._getframe(1).f_globals["__name__"]
    sections = {}
    for path, value in overrides.items():
        section, _, field = path.partition(".")
        current = sections.get(section, getattr(base, section))
        sections[section] = dataclasses.replace(current, **{field: value})
    namespace = {
        "__doc__": doc,
        "__module__": module,
        "__annotations__": {s: type(v) for s, v in sections.items()},
        "name": name,
        "base": base.name,
        "overrides": dict(overrides),
        **sections,
    }
    title = "".join(w.capitalize() for w in name.split("-"))
    return dataclasses.dataclass(frozen=True)(type(title, (base,), namespace))
