"""``nacjax compare`` with its methods run side by side, one process each, on one machine.

    python benchmarks/compare_parallel.py OUT --methods a,b,c --gpu 4 --cpu 2 --deadline 540 \\
        -- --set compare.train_seeds=[301] ...

Every method is one ``nacjax compare --methods NAME --out OUT/methods/NAME --resume``
process (the rule, references and conditions are the same for all, from the arguments
after ``--``): ``--gpu`` of them at a time on the accelerator (each allocating as it
needs, none preallocating), ``--cpu`` more on the host's cores (``JAX_PLATFORMS=cpu``,
pinned to their share of the cores), the longest-running methods first (those with the
most knobs; ``--given-order``: as listed). At ``--deadline`` seconds the unfinished ones are stopped: a method's part
is written when it ends, so a method still running is lost and reruns from its start on
the next call (``--resume``: finished methods are kept from ``OUT/methods``).

When every method has ended, ``OUT/merged`` holds one folder: the rules' union (the same
rule, references and conditions in every method's ``rule.json``, checked; the earliest
``written_wall``) and every method's part, and ``nacjax compare --resume`` writes its
tables and ``metrics.json`` there from those parts (nothing rerun). A timing line per
method goes to ``OUT/parallel.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path


def _knobs(name: str) -> int:
    from nacjax import compare

    return len(compare.METHODS[name].knobs)


def _merge(out: Path, names: list[str], rest: list[str]) -> int:
    """``out/merged``: the union of the methods' rules and parts, then the report."""
    merged = out / "merged"
    shutil.rmtree(merged, ignore_errors=True)  # written from the parts alone, afresh
    (merged / "parts").mkdir(parents=True)
    rules = [json.loads((out / "methods" / n / "rule.json").read_text()) for n in names]
    skip = ("knobs", "written_wall", "added_wall")
    first = {k: v for k, v in rules[0].items() if k not in skip}
    for n, r in zip(names, rules, strict=True):
        if {k: v for k, v in r.items() if k not in skip} != first:
            sys.exit(f"{n}: its rule.json differs from {names[0]}'s")
    union = {
        **first,
        "knobs": {m: k for r in rules for m, k in r["knobs"].items()},
        "written_wall": min(r["written_wall"] for r in rules),
    }
    (merged / "rule.json").write_text(json.dumps(union, indent=1))
    for n in names:
        for f in (out / "methods" / n / "parts").glob("*"):
            shutil.copy2(f, merged / "parts" / f.name)
    cmd = [sys.executable, "-m", "nacjax", "compare", *rest, "--methods", ",".join(names)]
    cmd += ["--set", "compare.ilc=none", "--out", str(merged), "--resume"]
    return subprocess.call(cmd)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    rest = argv[argv.index("--") + 1 :] if "--" in argv else []
    argv = argv[: argv.index("--")] if "--" in argv else argv
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("out", type=Path)
    p.add_argument("--methods", required=True)
    p.add_argument("--gpu", type=int, default=4, help="processes on the accelerator")
    p.add_argument("--cpu", type=int, default=0, help="processes on the host's cores")
    p.add_argument("--deadline", type=float, default=540.0, help="seconds, then stop")
    p.add_argument(
        "--given-order",
        action="store_true",
        help="start them as listed (default: most knobs first)",
    )
    a = p.parse_args(argv)
    names = [n.strip() for n in a.methods.split(",") if n.strip()]
    todo = [n for n in names if not (a.out / "methods" / n / "parts" / f"{n}.json").exists()]
    if not a.given_order:
        todo.sort(key=lambda n: -_knobs(n))
    cores = os.cpu_count() or 2
    per = max(1, cores // (a.cpu + 1)) if a.cpu else 0  # the accelerator's share: one more
    host = f"{a.cpu * per}-{cores - 1}" if a.cpu and a.cpu * per < cores else None
    slots = [("gpu", host)] * a.gpu + [
        ("cpu", f"{i * per}-{(i + 1) * per - 1}") for i in range(a.cpu)
    ]
    running: dict[int, tuple] = {}
    timing = {}
    start = time.time()
    (a.out / "methods").mkdir(parents=True, exist_ok=True)
    while todo or running:
        for slot, (kind, cpus) in enumerate(slots):
            if slot in running or not todo:
                continue
            name = todo.pop(0)
            folder = a.out / "methods" / name
            env = {**os.environ, "XLA_PYTHON_CLIENT_PREALLOCATE": "false"}
            cmd = [sys.executable, "-m", "nacjax", "compare", *rest, "--methods", name]
            cmd += ["--set", "compare.ilc=none", "--out", str(folder), "--resume"]
            if kind == "cpu":
                env["JAX_PLATFORMS"] = "cpu"
            if cpus:
                cmd = ["taskset", "-c", cpus, *cmd]
            if not (folder / "parts").exists() and folder.exists():
                shutil.rmtree(folder)  # a method stopped before its first part: afresh
            folder.mkdir(parents=True, exist_ok=True)
            log = open(folder / "log.txt", "a")  # noqa: SIM115 (closed when it ends)
            proc = subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT)
            running[slot] = (name, proc, log, time.time(), kind)
            print(f"{time.time() - start:6.0f} s  {name} on {kind} {cpus or ''}", flush=True)
        for slot, (name, proc, log, t0, kind) in list(running.items()):
            if proc.poll() is not None:
                log.close()
                timing[name] = {"device": kind, "wall_s": time.time() - t0, "rc": proc.returncode}
                print(f"{time.time() - start:6.0f} s  {name} ended: {timing[name]}", flush=True)
                del running[slot]
        if time.time() - start > a.deadline:
            for name, proc, log, t0, kind in running.values():
                proc.kill()
                log.close()
                timing[name] = {"device": kind, "wall_s": time.time() - t0, "rc": "stopped"}
            print(f"deadline: stopped {[r[0] for r in running.values()]}, left {todo}")
            break
        time.sleep(2)
    record = a.out / "parallel.json"
    old = json.loads(record.read_text()) if record.exists() else []
    record.write_text(json.dumps([*old, {"wall": time.time(), "timing": timing}], indent=1))
    done = [n for n in names if (a.out / "methods" / n / "parts" / f"{n}.json").exists()]
    if len(done) < len(names):
        print(f"not finished: {sorted(set(names) - set(done))}; rerun to go on")
        return 3
    return _merge(a.out, names, rest)


if __name__ == "__main__":
    raise SystemExit(main())
