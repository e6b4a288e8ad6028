"""A scenario's traced inputs: one rollout's ``(RolloutInputs, SlowSchedule)`` and its
parts (:attr:`Scenario.input_reads <nacjax.scenario.scenario.Scenario.input_reads>`),
which :func:`nacjax.scenario.program.batch_inputs` stacks for a batch."""

from __future__ import annotations

import jax
import numpy as np

from nacjax.loops.fast import make_inputs


def traced_inputs(config, plant):
    """``(RolloutInputs, SlowSchedule)`` of ``config`` (one rollout)."""
    _, params = config.network_and_params(plant)
    (ref, q0), variation, (gains, adapt_on) = (
        config.input_part(part, plant) for part in ("reference", "variation", "gains")
    )
    inputs = make_inputs(
        plant,
        ref,
        gains,
        variation=variation,
        net=params,
        adapt_on_time=adapt_on,
        q0=q0,
        seed=config.run.seed,
    )
    return inputs, config.input_part("schedule", plant)


def input_part(config, part: str, plant):
    """One part of ``config``'s traced inputs: ``reference``: the reference and the
    initial position; ``variation``; ``gains``: the gains and the time adaptation
    starts; ``schedule``: the slow loop's. The network's weights (static fields) and
    the noise key (``run.seed``) are the rest."""
    if part == "reference":
        ref = config.make_reference(plant)
        return ref, config.initial_position(plant, ref)
    if part == "variation":
        return config.identified_variation(plant)
    if part == "gains":
        return config.gains(plant.n_joints), config.law.adapt_on_s
    if part == "schedule":
        return config.slow_schedule()
    raise ValueError(f"no input part {part!r}: {', '.join(config.input_reads)}")


def input_parts(part: str, configs: list, plant):
    """:func:`input_part` of each of ``configs``, one after another, stacked on a leading
    axis (NumPy)."""
    values = [c.input_part(part, plant) for c in configs]
    return jax.tree_util.tree_map(lambda *xs: np.stack([np.asarray(x) for x in xs]), *values)
