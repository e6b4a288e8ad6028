"""What a scenario's protocol measured, as one record for every protocol, and its one
writer: callers read its warnings and diverged runs without knowing the protocol's
shape (systems I/II, controllers, a soak)."""

from __future__ import annotations

import dataclasses


@dataclasses.dataclass(frozen=True)
class ProtocolResult:
    """One protocol's result.

    Attributes:
      metrics: the numbers, as ``metrics.json`` holds them (the warnings added there
        by :meth:`write`).
      table: the lines of ``table.md``.
      warnings: what makes the numbers mean less than they seem, one sentence each.
      diverged: the runs that left ``run.divergence_bound`` (``'I'``, ``'adaptive'``,
        ``'II, reference seed 103'``, ...).
    """

    metrics: dict
    table: list[str]
    warnings: tuple[str, ...] = ()
    diverged: tuple[str, ...] = ()

    def warned_first(self, warnings) -> ProtocolResult:
        """The same result with ``warnings`` ahead of its own."""
        return dataclasses.replace(self, warnings=(*warnings, *self.warnings))

    def write(self, run) -> ProtocolResult:
        """``table.md`` and then ``metrics.json`` (the file that says the run finished)
        into ``run``'s folder, the diverged runs and the warnings at the end of the table,
        the warnings at the end of the metrics. Returns the result as written."""
        metrics = dict(self.metrics)
        lines = list(self.table)
        if self.diverged:
            lines += ["", f"Diverged (left run.divergence_bound): {', '.join(self.diverged)}"]
        if self.warnings:
            metrics["warnings"] = list(self.warnings)
            lines += ["", *(f"Warning: {w}" for w in self.warnings)]
        run.write_text("table.md", "\n".join(lines) + "\n")
        return dataclasses.replace(self, metrics=run.finish("metrics.json", metrics, stamp=False))
