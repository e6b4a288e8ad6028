"""One run of a command, the same for every command: its output folder claimed, its
progress said, its provenance and timing recorded, its outputs written whole.

    run = runs.start(out, settings, what="tuning run", finished="report.json", force=force)
    run.say("compiling …")
    ...
    run.finish("report.json", report)   # adds date, device, machine, jax, wall_s

The folder's ``run.json`` records the settings. The rules, for every command:

* ``--resume`` and ``--force`` together are refused;
* ``--force`` removes the finished file and the partial files before the run;
* a folder holding another run (other settings) with results or partial files is
  refused, naming each field that differs; so is ``--resume`` with other settings;
* a finished run is refused without ``--force`` (with ``--resume`` the command
  finishes what is missing, which may be nothing);
* partial files of the same run are refused without ``--resume``.

The finished file is written last, so its presence means the run completed.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
import sys
import time
from pathlib import Path

from nacjax.storage import flatten, machine, write_json, write_text_atomic


class OutputExistsError(ValueError):
    """An output folder holds a finished run, another run's files, or an unfinished run."""


def provenance() -> dict:
    """Where and when: date, JAX's version, its first device, the machine."""
    import jax

    return {
        "jax": jax.__version__,
        "device": str(jax.devices()[0].device_kind),
        "machine": machine(),
        "date": time.strftime("%Y-%m-%d"),
    }


@dataclasses.dataclass
class Run:
    out: Path
    what: str
    progress: bool = True
    started: float = dataclasses.field(default_factory=time.perf_counter)

    def say(self, msg: str) -> None:
        """A progress line on stderr (nothing with ``progress=False``)."""
        if self.progress:
            print(msg, file=sys.stderr, flush=True)

    def seconds(self) -> float:
        return time.perf_counter() - self.started

    def write_json(self, name: str, obj) -> Path:
        return write_json(self.out / name, obj)

    def write_text(self, name: str, text: str) -> Path:
        return write_text_atomic(self.out / name, text)

    def finish(self, name: str, report: dict, stamp: bool = True) -> dict:
        """Write the finished file ``name`` (with ``stamp``, the report gets ``wall_s``
        and :func:`provenance`); returns the report as written."""
        if stamp:
            report = {**report, "wall_s": self.seconds(), **provenance()}
        self.write_json(name, report)
        return report


def _with_defaults(old: dict, settings: dict, defaults: dict) -> tuple[dict, list[str]]:
    """``old`` with the settings it lacks that are at their default in ``settings``, and
    their dotted names."""
    flat_old, flat_new = flatten(old), flatten(settings)
    flat_defaults = json.loads(json.dumps(flatten(defaults), default=str))
    added = [
        k
        for k, v in flat_new.items()
        if k not in flat_old and k in flat_defaults and flat_defaults[k] == v
    ]
    if not added:
        return old, []
    out = json.loads(json.dumps(old))
    for k in added:
        *path, leaf = k.split(".")
        node = out
        for part in path:
            node = node.setdefault(part, {})
        node[leaf] = flat_new[k]
    return out, added


def start(
    out: str | Path,
    settings: dict,
    *,
    what: str,
    finished: str,
    partial: tuple[str, ...] = (),
    resume: bool = False,
    force: bool = False,
    progress: bool = True,
    defaults: dict | None = None,
) -> Run:
    """Claim ``out`` for a run with ``settings`` (JSON-able) under the module's rules.

    ``finished``: the file whose presence means the run completed; ``partial``: the
    files or folders an interrupted run leaves (for ``--resume``). ``defaults``: the
    settings' default values (same layout); a setting the recorded run does not have
    (added since it ran) is taken as its default, so a run recorded before it existed
    still resumes where the setting is at its default."""
    out = Path(out)
    if resume and force:
        raise OutputExistsError("give --resume or --force, not both")
    if force:
        for name in (finished, *partial):
            p = out / name
            shutil.rmtree(p) if p.is_dir() else p.unlink(missing_ok=True)
    settings = json.loads(json.dumps(settings, default=str))
    record = out / "run.json"
    done = (out / finished).exists()
    left = [n for n in partial if (out / n).exists() and _nonempty(out / n)]
    old = _read(record)
    if old is not None:
        old, added = _with_defaults(old, settings, defaults or {})
        if added and (resume or done or left):
            print(
                f"{out} was recorded before {', '.join(added)}: taken at the default",
                file=sys.stderr,
            )
    if old is not None and old != settings and (resume or done or left):
        diff = _differences(flatten(old), flatten(settings))
        if resume:
            raise OutputExistsError(
                f"--resume with settings other than those of the run in {out}: {diff} "
                "(run it with the same settings, or choose another --out)"
            )
        raise OutputExistsError(
            f"{out} holds another {what} ({diff}); choose another --out, or --force to replace it"
        )
    if done and not resume:
        raise OutputExistsError(
            f"{out} holds a finished {what} ({finished}); add --force to replace it, "
            "or choose another --out"
        )
    if left and not resume:
        raise OutputExistsError(
            f"{out} holds an unfinished {what} ({', '.join(left)}); rerun the same command "
            "with --resume to finish it, --force to start again, or choose another --out"
        )
    write_text_atomic(record, json.dumps(settings, indent=1, sort_keys=True) + "\n")
    return Run(out, what, progress)


SHOWN_DIFFERENCES = 6  # fields a refusal names; the rest are counted


def _differences(a: dict, b: dict) -> str:
    """``'field: old -> new; …'`` of the fields that differ, the first
    :data:`SHOWN_DIFFERENCES` of them (the count of the others after)."""
    keys = [k for k in sorted(set(a) | set(b)) if a.get(k) != b.get(k)]
    shown = "; ".join(f"{k}: {a.get(k)!r} -> {b.get(k)!r}" for k in keys[:SHOWN_DIFFERENCES])
    more = len(keys) - SHOWN_DIFFERENCES
    return shown + (f"; and {more} more (run.json holds them all)" if more > 0 else "")


def _nonempty(p: Path) -> bool:
    return not p.is_dir() or any(p.iterdir())


def _read(record: Path):
    try:
        old = json.loads(record.read_text())
    except (OSError, ValueError):
        return None
    return old if isinstance(old, dict) else None
