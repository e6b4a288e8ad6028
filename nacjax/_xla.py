"""Work around the XLA:CPU fusion-emitter slowdown of MJX programs.

Since jaxlib 0.7.1 the XLA:CPU fusion emitters generate code whose cost grows
exponentially with the depth of the quaternion chain that MJX kinematics builds
along a serial arm: measured on the 7-link Baxter model, ``jit(mjx.kinematics)``
takes ~0.4 s per call with the emitters and well under 1 ms without them, and
whole rollouts are 100-1000x slower (google-deepmind/mujoco#2957,
jax-ml/jax#33761). Trajectories are identical either way.

nacjax turns the emitters off for every program on the CPU:

* at import, by adding ``--xla_cpu_use_fusion_emitters=false`` to ``XLA_FLAGS``
  (read when JAX starts its CPU backend, so it also covers a user's own
  ``jax.jit`` around nacjax functions), and
* through :func:`jit`, which passes the same option per program, so nacjax's own
  compiled functions get it even when JAX was started before nacjax was imported.

A program that holds no MJX is better off with the emitters: they vectorise
``tanh`` and the other elementwise work, with bit for bit the same results (measured:
``docs/traps.md``). ``jit(fun, mjx=False)``
keeps them for such a program (the C path's closed loop, training, the real-time
controller step, a slow update alone).

Set ``NACJAX_CPU_FUSION_EMITTERS=1`` to keep the emitters everywhere (for benchmarking
the difference). ``tests/test_xla_canary.py`` fails loudly if the fix stops working.
jaxlib 0.11 no longer knows the flag (XLA aborts on an unknown flag in
``XLA_FLAGS``), so from that version on nothing is set.
"""

from __future__ import annotations

import functools
import importlib.metadata
import os

FLAG = "xla_cpu_use_fusion_emitters"


def _flag_known() -> bool:
    """Whether the installed jaxlib still has the flag (it was retired in 0.11)."""
    try:
        major, minor = (int(x) for x in importlib.metadata.version("jaxlib").split(".")[:2])
    except (importlib.metadata.PackageNotFoundError, ValueError):
        return False
    return (major, minor) < (0, 11)


ENABLED = os.environ.get("NACJAX_CPU_FUSION_EMITTERS", "0") != "1" and _flag_known()
COMPILER_OPTIONS = {FLAG: False} if ENABLED else {}


def _set_env_flag() -> None:
    flags = os.environ.get("XLA_FLAGS", "")
    if ENABLED and FLAG not in flags:
        os.environ["XLA_FLAGS"] = f"{flags} --{FLAG}=false".strip()


def jit(fun=None, *, mjx: bool = True, **kwargs):
    """``jax.jit`` with the CPU fusion emitters off where the program may hold MJX
    (``mjx``, the default); ``mjx=False`` keeps them on, overriding the process-wide
    flag (CPU-only options; not yet run on a GPU backend)."""
    import jax

    if fun is None:
        return functools.partial(jit, mjx=mjx, **kwargs)
    options = dict(COMPILER_OPTIONS) if mjx else {FLAG: True} if ENABLED else {}
    options.update(kwargs.pop("compiler_options", None) or {})
    return jax.jit(fun, compiler_options=options or None, **kwargs)


_set_env_flag()
