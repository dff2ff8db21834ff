"""A live terminal display of a teaching session (``bayesteach demo``), with rich."""

from __future__ import annotations

from typing import Any

import numpy as np
from rich.console import Console
from rich.live import Live
from rich.table import Table

__all__ = ["LiveProgress"]

#: a task variable with more values than this is shown by its most probable value
_MAX_LISTED = 6
#: the paper's names for its variables
_LABELS = {"mov": "Mov", "wrt": "WRT"}


def _short(p: float) -> str:
    """A probability in 3 characters: ``.42``, ``1.0``."""
    return "1.0" if p >= 0.995 else f"{p:.2f}"[1:]


class LiveProgress:
    """Shows, after every press: its number and time, the marginals of the model's task
    variables (a many-valued one, such as a separation, by its most probable value), their
    entropies, how the press was read and the task learned so far.

    Use as a context manager; pass :meth:`update` as ``simulate(..., on_signal=...)``.

    Parameters
    ----------
    n_balls : int
    model : optional
        The model (a :class:`~bayesteach.models.base.Readout`) whose belief is shown; its
        ``task_names`` are the columns, ``value_label`` names values. Without it: Mov and
        WRT over the balls, as the paper's model has them.
    enabled : bool
        False: record rows (:attr:`rows`) but display nothing.
    title : str, optional
    """

    def __init__(self, n_balls: int, *, model: Any = None, enabled: bool = True,
                 console: Console | None = None, title: str | None = None):
        self.n_balls = n_balls
        self.model = model
        self.enabled = enabled
        self.console = console or Console(stderr=True)
        if console is None and not self.console.is_terminal:
            # written to a file or a pipe: rich would assume 80 columns and cut the cells
            self.console.width = max(self.console.width, 132)
        self.title = title or "teaching: the robot's belief after each reward"
        if model is not None:
            self.names = tuple(getattr(model, "task_names", None) or model.static_names)
            self.values = {n: np.unique(model.static_values[:, model.static_names.index(n)])
                           for n in self.names}
        else:
            self.names = ("mov", "wrt")
            self.values = {"mov": np.arange(n_balls + 1), "wrt": np.arange(1, n_balls + 1)}
        self.rows: list[tuple[str, ...]] = []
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

    def _listed(self, name: str) -> bool:
        return self.values[name].size <= _MAX_LISTED

    def _label(self, name: str, value: int) -> str:
        if self.model is not None:
            return self.model.value_label(name, value)
        return "the robot itself" if value == 0 else f"ball {value}"

    def update(self, loop: Any, report: Any) -> None:
        """Add the row of one press (``loop``: the teaching loop, for the learned task)."""
        if not report.accepted:
            row = (str(report.signal), f"{report.t:6.1f}", "rejected",
                   *[""] * (len(self.names) + 2))
        else:
            cells = []
            for n in self.names:
                m = report.marginals[n]
                if self._listed(n):
                    cells.append(" ".join(_short(p) for p in m.values()))
                else:
                    best = max(m, key=m.get)
                    cells.append(f"{self._label(n, best)} {_short(m[best])}")
            kind = max(report.type, key=report.type.get)
            learned = getattr(loop, "learned", None)
            task = ""
            if callable(learned):
                lt = learned()
                d = "?" if lt.distance_mm is None else f"{lt.distance_mm:.0f}"
                task = (f"{lt.mov}->{lt.wrt} @{d} {_short(lt.probability)}"
                        + (" sure" if lt.confident else ""))
            row = (str(report.signal), f"{report.t:6.1f}", *cells,
                   " ".join(f"{report.entropy_bits[n]:.2f}" for n in self.names),
                   f"{kind} {_short(report.type[kind])}", task)
        self.rows.append(row)
        if self._live is not None:
            self._live.update(self._table())

    def columns(self) -> list[str]:
        """The table's column headers."""
        heads = []
        for n in self.names:
            label = _LABELS.get(n, n)
            v = self.values[n]
            heads.append(f"P({label}={v[0]}..{v[-1]})" if self._listed(n)
                         else f"{label} (mode, P)")
        entropies = ",".join(_LABELS.get(n, n)[:3] for n in self.names)
        return ["#", "t (s)", *heads, f"H({entropies})", "read as (P)", "learned (P)"]

    def _table(self) -> Table:
        t = Table(title=self.title, expand=False, padding=(0, 1))
        heads = self.columns()
        for i, col in enumerate(heads):
            right = i < 2
            t.add_column(col, justify="right" if right else "left", no_wrap=True)
        for r in self.rows:
            t.add_row(*r)
        return t
