"""A live terminal display of a teaching session (``bayesteach demo``), with rich."""

from __future__ import annotations

from typing import Any

from rich.console import Console
from rich.live import Live
from rich.table import Table

__all__ = ["LiveProgress"]


def _short(p: float) -> str:
    """A probability in 3 characters: ``.42``, ``1.0``."""
    return "1.0" if p >= 0.995 else f"{p:.2f}"[1:]


class LiveProgress:
    """Shows, after every reward: signal count, P(Mov), P(WRT) and their entropies.

    Use as a context manager; pass :meth:`update` as ``simulate(..., on_signal=...)``.
    """

    def __init__(self, n_balls: int, *, enabled: bool = True, console: Console | None = None):
        self.n_balls = n_balls
        self.enabled = enabled
        self.console = console or Console(stderr=True)
        self._rows: list[tuple[str, ...]] = []
        self._live: Live | None = None

    def __enter__(self) -> LiveProgress:
        if self.enabled:
            self._live = Live(self._table(), console=self.console, refresh_per_second=8,
                              transient=False)
            self._live.__enter__()
        return self

    def __exit__(self, *exc: Any) -> None:
        if self._live is not None:
            self._live.__exit__(*exc)
            self.console.print()

    def update(self, loop: Any, report: Any) -> None:
        if report.accepted:
            mov, wrt = report.marginals["mov"], report.marginals["wrt"]
            best_m = max(mov, key=mov.get)
            best_w = max(wrt, key=wrt.get)
            row = (str(report.signal), f"{report.t:6.1f}",
                   " ".join(_short(p) for p in mov.values()),
                   " ".join(_short(p) for p in wrt.values()),
                   f"{report.entropy_bits['mov']:.2f}", f"{report.entropy_bits['wrt']:.2f}",
                   max(report.type, key=report.type.get)[:5],
                   f"{best_m}->{best_w}")
        else:
            row = (str(report.signal), f"{report.t:7.1f}", "rejected", "", "", "", "", "")
        self._rows.append(row)
        if self._live is not None:
            self._live.update(self._table())

    def _table(self) -> Table:
        b = self.n_balls
        t = Table(title="teaching: the robot's belief after each reward", expand=False,
                  padding=(0, 1))
        for col, just in (("#", "right"), ("t (s)", "right"),
                          (f"P(Mov=0..{b})", "left"), (f"P(WRT=1..{b})", "left"),
                          ("H(Mov)", "right"), ("H(WRT)", "right"), ("type", "left"),
                          ("task", "left")):
            t.add_column(col, justify=just, no_wrap=True)
        for r in self._rows:
            t.add_row(*r)
        return t
