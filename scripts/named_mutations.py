"""Hand-written mutations, each applied alone to a copy of the tree and run against the
tests that should catch it.

    python scripts/named_mutations.py              # the control laws' (the audit's six)
    python scripts/named_mutations.py --group peers  # each peer's terms and the tuning rule's
    python scripts/named_mutations.py --group peers --only Neural-Fly  # those named so

Prints, per mutation, whether the tests caught it, in how long, and which tests
failed (results: ``benchmarks/results/*named_mutations*.md``).
"""

import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = str(Path(__file__).resolve().parents[1])
CONTROL = "tests/test_control_references.py"
MUT = [
    (
        "remove the switching term",
        "nacjax/controllers/adaptive.py",
        "cmd = Y @ a_hat - gains.ks * s - switching_term(gains, s, switching)",
        "cmd = Y @ a_hat - gains.ks * s",
        CONTROL,
    ),
    (
        "invert the dead-zone condition",
        "nacjax/adaptation/laws.py",
        "safe_norm(signals.s) <= width",
        "safe_norm(signals.s) > width",
        CONTROL,
    ),
    (
        "remove projection",
        "nacjax/adaptation/laws.py",
        "return (state.a0 + scale * target - a_hat) / dt, state",
        "return a_dot, state",
        CONTROL,
    ),
    (
        "flip the sign of PD's K2 term",
        "nacjax/controllers/pd_baseline.py",
        "- gains.k2 * edot",
        "+ gains.k2 * edot",
        CONTROL,
    ),
    (
        "flip sigma's sign",
        "nacjax/adaptation/laws.py",
        "a_dot - sigma * (a_hat - state.a0)",
        "a_dot + sigma * (a_hat - state.a0)",
        CONTROL,
    ),
    (
        "drop prox and l2 from the slow update's loss",
        "nacjax/loops/slow_update.py",
        "+ gains.prox * _sum_sq(diff)\n        + gains.l2 * _sum_sq(weights)",
        "",
        CONTROL,
    ),
]
PEERS = [
    (
        "Neural-Fly: drop the forgetting of a-hat",
        "nacjax/adaptation/covariance.py",
        "a_dot = -forget * (a_hat - state.a0) - P @",
        "a_dot = -P @",
        "tests/test_peer_laws.py",
    ),
    (
        "Neural-Fly: drop the process noise Q",
        "nacjax/adaptation/covariance.py",
        "+ Q * jnp.eye(n, dtype=P.dtype)",
        "",
        "tests/test_peer_laws.py",
    ),
    (
        "Neural-Fly: drop the gain's forgetting -2 lambda P",
        "nacjax/adaptation/covariance.py",
        "P_dot = -2.0 * forget * P + Q",
        "P_dot = Q",
        "tests/test_peer_laws.py",
    ),
    (
        "composite (Slotine & Li 1989): no gain update",
        "nacjax/adaptation/least_squares.py",
        "P_next = gain_step(P, W, R, lam, dt)",
        "P_next = P",
        "tests/test_composite_ls.py",
    ),
    (
        "composite: no bounded-gain forgetting",
        "nacjax/adaptation/least_squares.py",
        "lam = forgetting(P, P0m, lambda0, k0)",
        "lam = 0.0 * lambda0",
        "tests/test_composite_ls.py",
    ),
    (
        "composite: drop the prediction term kappa",
        "nacjax/adaptation/least_squares.py",
        " + kappa * (W.T @ eps) / R)",
        ")",
        "tests/test_composite_ls.py",
    ),
    (
        "Slotine-Li: the law in the command's units (K^-1 Y_r)",
        "nacjax/controllers/adaptive.py",
        "    return Y_law / network.law_units[:, None], Y_law",
        "    return Y_law / network.law_units[:, None], Y_law / network.law_units[:, None]",
        "tests/test_peer_laws.py",
    ),
    (
        "DMRAC: fit the applied command, not the adaptive element's output",
        "nacjax/loops/buffer.py",
        "return buf.x[idx], buf.nu[idx], valid",
        "return buf.x[idx], buf.theta_m[idx], valid",
        "tests/test_dmrac.py",
    ),
    (
        "gradient ILC: the step gamma |e|^2 / |G'e|^2",
        "nacjax/ilc/laws.py",
        "    beta = line_search_step(gte, ggte)\n",
        "    beta = 1.0 / np.maximum(_sq_norm(gte), 1e-30)\n",
        "tests/test_ilc.py",
    ),
    (
        "tail_gain: the last columns at the others' gain",
        "nacjax/adaptation/laws.py",
        "return a_dot.at[-n:].set(tail), state",
        "return a_dot, state",
        CONTROL,
    ),
    (
        "the tuning rule: no gain margin",
        "nacjax/compare/grid.py",
        "bad = ran_away(line, runaway) if log and margin > 1 else set()",
        "bad = set()",
        "tests/test_compare.py",
    ),
]
GROUPS = {"control": MUT, "peers": PEERS}
group = sys.argv[sys.argv.index("--group") + 1] if "--group" in sys.argv else "control"
# --only TEXT: the mutations whose name holds TEXT (repeatable)
only = [sys.argv[i + 1] for i, a in enumerate(sys.argv) if a == "--only"]
dst = os.path.join(tempfile.mkdtemp(), "tree")
shutil.copytree(
    ROOT,
    dst,
    ignore=shutil.ignore_patterns(
        ".git", ".venv", ".whl", ".mut", "results", "__pycache__", ".jax_cache"
    ),
)
env = dict(os.environ, PYTHONPATH=dst)
for name, path, old, new, tests in GROUPS[group]:
    if only and not any(o in name for o in only):
        continue
    p = os.path.join(dst, path)
    src = open(p).read()
    assert old in src, (name, old)
    open(p, "w").write(src.replace(old, new))
    t = time.perf_counter()
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "pytest",
            "-q",
            "-p",
            "no:cacheprovider",
            tests,
        ],
        cwd=dst,
        env=env,
        capture_output=True,
        text=True,
    )
    open(p, "w").write(src)
    failed = [x for x in r.stdout.splitlines() if x.startswith("FAILED")]
    print(
        f"{name}: {'caught' if r.returncode else 'SURVIVED'} in {time.perf_counter() - t:.0f} s; {len(failed)} failing: {[f.split('::')[1].split(' ')[0] for f in failed]}",
        flush=True,
    )
