"""Flags of the command line: those of a config dataclass generated from its fields (type,
default and help from the class itself), and the ones every command shares."""

from __future__ import annotations

import dataclasses
import inspect
import re
import typing
from pathlib import Path


def attribute_docs(cls) -> dict[str, str]:
    """``name -> text`` of the ``Attributes:`` section of ``cls``' docstring (Google
    style; ``a, b: text`` documents both)."""
    doc = inspect.getdoc(cls) or ""
    _, _, section = doc.partition("Attributes:\n")
    out, names = {}, []
    for line in section.splitlines():
        m = re.match(r"^  ([\w, ]+):\s*(.*)$", line)
        if m:
            names = [n.strip() for n in m.group(1).split(",")]
            for n in names:
                out[n] = m.group(2)
        elif line.startswith("    ") and names:
            for n in names:
                out[n] += " " + line.strip()
        elif line.strip() and not line.startswith(" "):
            break
    return out


def _first_sentence(text: str) -> str:
    """The first sentence of a docstring's text, its reST markup taken out."""
    text = re.sub(r":\w+:`~?([^`]+)`", r"\1", text).replace("``", "")
    return re.split(r"(?<=[a-z0-9)])\. ", text, maxsplit=1)[0].rstrip(".")


def _scalar(annotation):
    """``int``, ``float``, ``str`` or ``bool`` of a field's annotation (``X | None`` -> ``X``)."""
    if isinstance(annotation, str):
        annotation = eval(annotation, vars(typing))  # noqa: S307 - the class's own annotation
    args = [a for a in typing.get_args(annotation) if a is not type(None)]
    return args[0] if args else annotation


def config_flags(
    parser, cls, flags: dict[str, str], defaults: dict[str, str] | None = None, choices=None
):
    """Add ``--flag`` for each field of dataclass ``cls`` named in ``flags`` (field ->
    spelling). Each flag defaults to ``None`` (the class's own default applies), its help
    is the field's documentation and its default, or ``defaults[field]`` where the
    default is not the class's (e.g. a per-plant recipe); ``choices``: field -> values."""
    docs, fields = attribute_docs(cls), {f.name: f for f in dataclasses.fields(cls)}
    hints = typing.get_type_hints(cls)
    for name, flag in flags.items():
        f = fields[name]
        kind = _scalar(hints.get(name, f.type))
        default = (defaults or {}).get(name, f"default {f.default!r}".replace("'", ""))
        text = f"{_first_sentence(docs.get(name, name.replace('_', ' ')))} ({default})"
        text = text.replace("%", "%%")  # argparse formats help with %
        if kind is bool:
            parser.add_argument(flag, dest=name, action="store_true", default=None, help=text)
        elif name in (choices or {}):
            parser.add_argument(flag, dest=name, choices=choices[name], help=text)
        else:
            metavar = {int: "N", float: "X"}.get(kind, "VALUE")
            parser.add_argument(flag, dest=name, type=kind, metavar=metavar, help=text)


def config_values(args, cls) -> dict:
    """The fields of ``cls`` given on the command line (flags left out are ``None``)."""
    names = {f.name for f in dataclasses.fields(cls)}
    return {k: v for k, v in vars(args).items() if k in names and v is not None}


def add_out(parser, default: str) -> None:
    parser.add_argument("--out", type=Path, help=f"output folder (default {default})")


def add_run_control(parser, resume: str | None = None, progress: bool = True) -> None:
    """``--force``; ``--resume`` where the command can finish an interrupted run;
    ``--no-progress``."""
    parser.add_argument(
        "--force", action="store_true", help="replace a finished run in --out (refused without)"
    )
    if resume:
        parser.add_argument("--resume", action="store_true", help=resume)
    if progress:
        parser.add_argument("--no-progress", action="store_true", help="no progress messages")


def add_plant(parser, model_help: str) -> None:
    from nacjax.plants import PLANTS

    parser.add_argument("--plant", choices=sorted(PLANTS), help="a shipped plant")
    parser.add_argument("--model", help=model_help)


def add_scenario_inputs(parser, gains: bool = True) -> None:
    """``--set``, ``--model``, ``--network`` and (with ``gains``) ``--gains``."""
    parser.add_argument(
        "--set",
        action="append",
        metavar="FIELD=VALUE",
        help="override a config field (repeatable) by its path, e.g. --set "
        "run.duration_s=30, or by its name where one section has it (--set duration_s=30)",
    )
    parser.add_argument(
        "--model",
        metavar="PATH",
        help="an MJCF of your own (position actuators on hinge joints) in place of the "
        "scenario's arm; runs on the ideal drive (eq. 1)",
    )
    from nacjax.checkpoint import shipped_names

    parser.add_argument(
        "--network",
        metavar="PATH",
        help="the regressor network: the --out folder of nacjax train (or its network/), "
        f"a shipped one ({', '.join(shipped_names())}) or exact (the plant's own model)",
    )
    if gains:
        parser.add_argument(
            "--gains",
            metavar="FILE",
            help="field values from a JSON file (tuned.json of nacjax tune); --set wins over it",
        )
