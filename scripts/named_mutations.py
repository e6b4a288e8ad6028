"""The six hand-written mutations an audit found surviving the old tests, each applied
to a copy of the tree and run against ``tests/test_control_references.py``.

    python scripts/named_mutations.py

Prints, per mutation, whether the tests caught it, in how long, and which tests
failed (results: ``benchmarks/results/*named_mutations.md``).
"""

import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = str(Path(__file__).resolve().parents[1])
MUT = [
    (
        "remove the switching term",
        "nacjax/controllers/adaptive.py",
        "cmd = Y @ a_hat - gains.ks * s - switching_term(gains, s, switching)",
        "cmd = Y @ a_hat - gains.ks * s",
    ),
    (
        "invert the dead-zone condition",
        "nacjax/adaptation/laws.py",
        "safe_norm(signals.s) <= width",
        "safe_norm(signals.s) > width",
    ),
    (
        "remove projection",
        "nacjax/adaptation/laws.py",
        "return (state.a0 + scale * target - a_hat) / dt, state",
        "return a_dot, state",
    ),
    (
        "flip the sign of PD's K2 term",
        "nacjax/controllers/pd_baseline.py",
        "- gains.k2 * edot",
        "+ gains.k2 * edot",
    ),
    (
        "flip sigma's sign",
        "nacjax/adaptation/laws.py",
        "a_dot - sigma * (a_hat - state.a0)",
        "a_dot + sigma * (a_hat - state.a0)",
    ),
    (
        "drop prox and l2 from the slow update's loss",
        "nacjax/loops/slow_update.py",
        "+ gains.prox * _sum_sq(diff)\n        + gains.l2 * _sum_sq(weights)",
        "",
    ),
]
dst = os.path.join(tempfile.mkdtemp(), "tree")
shutil.copytree(
    ROOT,
    dst,
    ignore=shutil.ignore_patterns(
        ".git", ".venv", ".whl", ".mut", "results", "__pycache__", ".jax_cache"
    ),
)
env = dict(os.environ, PYTHONPATH=dst)
for name, path, old, new in MUT:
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
            "tests/test_control_references.py",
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
