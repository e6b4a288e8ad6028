"""One controller tick compiled to machine code: :class:`NativeStep`, the
:class:`~nacjax.controllers.RealtimeStep` of a loop on a robot's clock without XLA.

A jitted step costs its dispatch on every call, and after the loop has slept a
period that cost grows (measured in ``docs/realtime.md``). :class:`NativeStep`
computes the same tick in C++
(``native_step.cc``, built on first use by :mod:`nacjax._native`), called through
``ctypes`` on NumPy buffers held for the whole run: the command, the law's Euler
step, saturation and the fault guard of a controller built by
:func:`~nacjax.controllers.make_controller` with a
:class:`~nacjax.networks.RegressorNetwork`, operation for operation in float32
(``tests/test_native_step.py`` holds it to ``Controller.step``). A slow update's
weights go in with :meth:`NativeStep.set_regressor`: a new vector, nothing compiled.

:func:`realtime_step` picks it where it can run (and says why not where it cannot:
no compiler, the exact model as network, a controller of one's own) and
:class:`RealtimeStep` otherwise.
"""

from __future__ import annotations

import ctypes
import functools
from pathlib import Path

import jax
import numpy as np

from nacjax import _native
from nacjax.adaptation.registry import ordered
from nacjax.networks.regressor import RegressorNetwork

SOURCE = Path(__file__).with_name("native_step.cc")
ACTIVATIONS = ("tanh", "relu", "elu", "gelu", "softplus", "sigmoid", "swish")
MODIFICATIONS = {"normalised": 1, "sigma": 2, "dead_zone": 3, "projection": 4}
LAYERS = ("fc1", "fc2", "fc3", "conv1", "conv2")
# the spec's int32 words; the C++ reads them through the header generated from this
SPEC = (
    ("n", "kind", "form", "switching", "features", "width", "conv_width", "layer_features")
    + ("position_feature", "symmetric", "activation", "mod_count", "mod0", "mod1", "mod2")
    + ("mod3", "p_kind", "limited", "guarded", "supervised")
    + tuple(f"{layer}_{part}" for layer in LAYERS for part in ("kernel", "bias"))
    + ("mean", "std")  # ... offsets into the weights; into the constants:
    + ("lam", "ks", "k", "phi", "k1", "k2", "P", "sigma", "dead_zone", "radius", "gamma")
    + ("dt", "lower", "upper", "max_step", "sup_bound", "sup_ticks")
)
BACKENDS = ("auto", "native", "xla")
# the wrappers around the controller it computes, innermost first
WRAPPINGS = tuple(
    tuple(w for w, on in zip(("saturated", "supervised", "fault_guard"), bits, strict=True) if on)
    for bits in np.ndindex(2, 2, 2)
)


class NotNative(ValueError):
    """The controller cannot run as a :class:`NativeStep` (the message says why)."""


def header() -> str:
    """:data:`SPEC` as C++: ``kN``, ``kKind``, … (each word's index)."""

    def camel(name):
        return "k" + "".join(w[:1].upper() + w[1:] for w in name.split("_"))

    lines = [f"constexpr int {camel(name)} = {i};" for i, name in enumerate(SPEC)]
    return "#pragma once\n" + "\n".join(lines) + "\n"


def _cpu() -> str:
    """What ``-march=native`` compiles for (part of the build's key)."""
    try:
        with open("/proc/cpuinfo") as f:
            return next((line for line in f if line.startswith("flags")), "")
    except OSError:
        return ""


@functools.lru_cache(maxsize=1)
def library() -> ctypes.CDLL:
    """The built step (raises :class:`NotNative` where it cannot be built)."""
    try:
        lib = _native.load(
            "native_step",
            SOURCE,
            {"native_spec.h": header()},
            ["-O3", "-march=native", "-fno-trapping-math"],
            _cpu(),
        )
    except (OSError, RuntimeError) as e:
        raise NotNative(f"the C++ step cannot be built here ({e})") from None
    p = ctypes.c_void_p
    lib.nacjax_control_tick.argtypes = [p] * 7
    lib.nacjax_control_tick.restype = None
    lib.nacjax_control_work.argtypes = [p]
    lib.nacjax_control_work.restype = ctypes.c_int64
    lib.nacjax_tanh.argtypes = [p, p, ctypes.c_int64]
    lib.nacjax_tanh.restype = None
    return lib


def usable() -> bool:
    """Whether the C++ step can be built and loaded here."""
    try:
        library()
    except NotNative:
        return False
    return True


def tanh(x) -> np.ndarray:
    """The step's tanh, for checking it (float32)."""
    x = np.ascontiguousarray(x, np.float32)
    y = np.empty_like(x)
    library().nacjax_tanh(x.ctypes.data, y.ctypes.data, x.size)
    return y


def _leaf_names(tree) -> list[str]:
    """``'weights/fc1/kernel'``, ``'stats/mean'``, … in the order of the tree's leaves."""

    def part(key):
        return str(getattr(key, "key", getattr(key, "name", key)))

    paths = jax.tree_util.tree_flatten_with_path(tree)[0]
    return ["/".join(part(k) for k in path) for path, _ in paths]


def _network_words(network, regressor, words: dict) -> int:
    """The network's spec words (into ``words``); returns the number of its weights'
    arrays."""
    if not isinstance(network, RegressorNetwork):
        kind = type(network).__name__
        raise NotNative(f"the network is a {kind}, not a RegressorNetwork")
    cfg = network.config
    if cfg.activation not in ACTIVATIONS:
        raise NotNative(f"activation {cfg.activation!r} has no C++ version")
    names, leaves = _leaf_names(regressor), jax.tree_util.tree_leaves(regressor)
    layers = LAYERS[:3] if cfg.n_joints == 1 else LAYERS
    wanted = [f"weights/{layer}/{part}" for layer in layers for part in ("kernel", "bias")]
    wanted += ["stats/mean", "stats/std"]
    if sorted(names) != sorted(wanted):
        raise NotNative(f"the regressor's parameters {names} are not the network's {wanted}")
    at = 0
    for name, leaf in zip(names, leaves, strict=True):
        words[name.split("/", 1)[1].replace("/", "_")] = at
        at += int(np.size(leaf))
    words.update(
        width=cfg.width,
        conv_width=cfg.conv_width,
        layer_features=cfg.layer_features,
        position_feature=int(cfg.position_feature),
        symmetric=int(cfg.symmetric_velocity),
        activation=ACTIVATIONS.index(cfg.activation),
    )
    return len(leaves)


def _constants(gains, controller, n: int, big_n: int, words: dict) -> np.ndarray:
    """The gains, the law's and the limits as one float32 vector (offsets into ``words``)."""
    parts = []

    def put(name, value, shape):
        value = np.asarray(value, np.float32)
        if value.shape != shape:
            raise NotNative(f"gain {name} has shape {value.shape}, a step takes {shape}")
        words[name] = sum(p.size for p in parts)
        parts.append(value.ravel())

    a, law = gains.adaptive, gains.adaptation
    for name in ("lam", "ks", "k", "phi"):
        put(name, getattr(a, name), (n,))
    put("k1", gains.pd.k1, (n,))
    put("k2", gains.pd.k2, (n,))
    P = np.asarray(law.P, np.float32)
    words["p_kind"] = P.ndim
    put("P", P, {0: (), 1: (big_n,), 2: (big_n, big_n)}.get(P.ndim, (-1,)))
    for name in ("sigma", "dead_zone", "radius", "gamma"):
        put(name, getattr(law, name), ())
    put("dt", controller.dt, ())
    limits = controller.limits
    inf = np.full(n, np.inf, np.float32)
    put("lower", -inf if limits is None else limits.lower, (n,))
    put("upper", inf if limits is None else limits.upper, (n,))
    put("max_step", inf if limits is None else limits.max_step, (n,))
    bound, ticks = controller.structure.supervisor or (np.inf, np.inf)
    put("sup_bound", bound, ())
    put("sup_ticks", ticks, ())
    return np.concatenate(parts)


class NativeStep:
    """``theta_m = step(q, qd, ref_q, ref_qd, ref_qdd)``: one tick in C++, the state
    kept inside; :class:`~nacjax.controllers.RealtimeStep`'s arguments and methods.

    Raises :class:`NotNative` for a controller it does not compute (the message says
    what); :func:`realtime_step` then falls back to :class:`RealtimeStep`.
    """

    backend = "native"

    def __init__(self, controller, gains, regressor, state, adapt=True):
        structure = controller.structure
        if structure is None:
            raise NotNative("the controller was not built by make_controller")
        if structure.wrappers not in WRAPPINGS:
            raise NotNative(f"wrappers {structure.wrappers} in this order have no C++ version")
        unknown = [m for m in structure.modifications if m not in MODIFICATIONS]
        if structure.base != "gradient" or unknown:
            raise NotNative(
                f"the law ({structure.base}, {', '.join(unknown) or 'no other modification'}) "
                "has no C++ version"
            )
        self._adapt = None if adapt is None else bool(adapt)
        self._treedef = jax.tree_util.tree_structure(state)
        a_hat, last = (np.asarray(x, np.float32) for x in (state.a_hat, state.last_command))
        anchors = jax.tree_util.tree_leaves(state.adapt_state)
        if any(np.shape(x) != a_hat.shape for x in anchors):
            raise NotNative("the law keeps a state other than its anchor a0")
        self._anchors = len(anchors)
        self._supervised = "supervised" in structure.wrappers
        watch = np.zeros(2, np.float32)  # the supervisor's tripped flag, ticks at a limit
        if self._supervised:
            inner, sup = state.memory
            if jax.tree_util.tree_leaves(inner):
                raise NotNative("the supervised controller keeps a memory of its own")
            watch = np.asarray([sup.tripped, sup.at_limit], np.float32)
            if anchors and not np.array_equal(np.asarray(anchors[0]), np.asarray(sup.a0)):
                raise NotNative("the supervisor resets â to another a0 than the law's anchor")
            anchors = anchors or [sup.a0]
        elif jax.tree_util.tree_leaves(state.memory):
            raise NotNative("the controller keeps a memory (a law that predicts)")
        n, big_n = last.size, a_hat.size
        self._n, self._big_n = n, big_n
        mods = ordered(structure.modifications)
        words = {
            "n": n,
            "features": big_n,
            "kind": int(structure.kind == "adaptive"),
            "form": int(structure.form == "desired"),
            "switching": int(structure.switching == "saturation"),
            "mod_count": len(mods),
            "limited": int("saturated" in structure.wrappers),
            "guarded": int("fault_guard" in structure.wrappers),
            "supervised": int(self._supervised),
            **{f"mod{i}": MODIFICATIONS[m] for i, m in enumerate(mods)},
        }
        if structure.kind == "adaptive":
            self._net_leaves = _network_words(controller.network, regressor, words)
            self._regressor_size = sum(
                int(np.size(x)) for x in jax.tree_util.tree_leaves(regressor)
            )
        else:
            self._net_leaves, self._regressor_size = 0, 0
        self._constants = _constants(gains, controller, n, big_n, words)
        self._spec = np.array([words.get(name, 0) for name in SPEC], np.int32)
        lib = library()
        self._tick = lib.nacjax_control_tick
        self._work = np.zeros(int(lib.nacjax_control_work(self._spec.ctypes.data)), np.float32)
        a0 = np.asarray(anchors[0], np.float32) if anchors else np.zeros(big_n, np.float32)
        self._state = np.concatenate([a_hat, a0, last, watch]).astype(np.float32)
        self._in = np.zeros(5 * n + 1, np.float32)
        self._out = np.zeros(2 * n + 1, np.float32)
        self._weights = (
            self.flat_regressor(regressor) if self._regressor_size else np.zeros(1, np.float32)
        )
        # the call's arguments, their addresses taken once (the buffers live as long as
        # the step); the weights' (index 2) changes with set_regressor
        buffers = (self._spec, self._constants, self._weights, self._state, self._in)
        self._args = [ctypes.c_void_p(x.ctypes.data) for x in (*buffers, self._out, self._work)]

    def flat_regressor(self, regressor) -> np.ndarray:
        """``regressor``'s weights as the one float32 vector the step takes (refused if
        its shapes differ from the network's)."""
        leaves = jax.tree_util.tree_leaves(regressor)
        sizes = [int(np.size(x)) for x in leaves]
        if sum(sizes) != self._regressor_size or len(leaves) != self._net_leaves:
            raise ValueError(
                f"the new regressor has {sum(sizes)} numbers in {len(leaves)} arrays, the "
                f"step {self._regressor_size} in {self._net_leaves}: not the same network"
            )
        return np.concatenate([np.ravel(np.asarray(x, np.float32)) for x in leaves])

    def set_regressor(self, regressor) -> None:
        """Use ``regressor``'s weights from the next tick on (a pytree, or the vector
        of :meth:`flat_regressor`)."""
        flat = regressor if isinstance(regressor, np.ndarray) else None
        if flat is None or flat.shape != self._weights.shape or flat.dtype != np.float32:
            flat = self.flat_regressor(regressor)
        self._weights = np.ascontiguousarray(flat)
        self._args[2] = ctypes.c_void_p(self._weights.ctypes.data)

    def __call__(self, q, qd, ref_q, ref_qd, ref_qdd, adapt=True) -> np.ndarray:
        """Motor positions ``θ_m`` ``(n,)`` (see :class:`RealtimeStep`)."""
        n, x = self._n, self._in
        try:
            x[:n], x[n : 2 * n], x[2 * n : 3 * n] = q, qd, ref_q
            x[3 * n : 4 * n], x[4 * n : 5 * n] = ref_qd, ref_qdd
        except ValueError:
            raise ValueError(
                f"q, qd and the reference must each have shape ({n},), "
                f"got {[np.shape(v) for v in (q, qd, ref_q, ref_qd, ref_qdd)]}"
            ) from None
        x[5 * n] = float(adapt if self._adapt is None else self._adapt)
        self._tick(*self._args)
        return self._out[:n].copy()

    @property
    def saturated(self) -> np.ndarray:
        """The last tick's saturation flags ``(n,)``."""
        return self._out[self._n : 2 * self._n] > 0

    @property
    def fault(self) -> int:
        """The last tick's fault bits (0 when all was well)."""
        return int(self._out[-1])

    def host_state(self):
        """The controller state after the last tick (NumPy)."""
        big_n, n, s = self._big_n, self._n, self._state.copy()
        a0, last = s[big_n : 2 * big_n], s[2 * big_n : 2 * big_n + n]
        leaves = [s[:big_n]] + [a0] * self._anchors + [last]
        if self._supervised:  # SupervisorState(tripped, at_limit, a0)
            leaves += [s[2 * big_n + n], s[2 * big_n + n + 1], a0]
        return jax.tree_util.tree_unflatten(self._treedef, leaves)

    state = property(host_state)


def realtime_step(controller, gains, regressor, state, adapt=True, backend="auto", say=None):
    """The step a real-time loop calls: a :class:`NativeStep` where it can run
    (``backend='auto'`` or ``'native'``; ``'native'`` raises :class:`NotNative`
    where it cannot, ``'auto'`` says why through ``say`` and falls back), else a
    :class:`~nacjax.controllers.RealtimeStep` (``'xla'``)."""
    from nacjax.controllers.realtime import RealtimeStep

    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if backend != "xla":
        try:
            return NativeStep(controller, gains, regressor, state, adapt)
        except NotNative as why:
            if backend == "native":
                raise
            if say is not None:
                say(f"  the control step runs through XLA: {why}")
    return RealtimeStep(controller, gains, regressor, state, adapt)
