"""Typed errors raised by the inference engines."""

from __future__ import annotations

__all__ = ["InconsistentEvidence", "MemoryCapExceeded", "TypeHistoryNotKept"]


class InconsistentEvidence(ValueError):
    """Every hypothesis has probability zero after a signal (model.md, "Posterior").

    The engine that raises it has left its posterior exactly as it was before the signal.
    """

    def __init__(self, signal_index: int, detail: str = "") -> None:
        self.signal_index = signal_index
        self.detail = detail
        msg = "inconsistent evidence: every hypothesis gives this signal probability zero"
        super().__init__(f"{msg} ({detail})" if detail else msg)


class MemoryCapExceeded(MemoryError):
    """An engine would need more memory than its configured cap for the next update."""

    def __init__(self, engine: str, needed_bytes: int, cap_bytes: int, what: str) -> None:
        self.needed_bytes = needed_bytes
        self.cap_bytes = cap_bytes
        other = "" if engine == "collapsed" else ", or use the 'collapsed' engine"
        super().__init__(
            f"{engine}: {what} needs about {needed_bytes / 2**30:.2f} GiB, over the memory cap of "
            f"{cap_bytes / 2**30:.2f} GiB (raise memory_cap_bytes{other})"
        )


class TypeHistoryNotKept(ValueError):
    """``Posterior.sample`` on an engine built not to keep what sampling type histories needs
    (``collapsed`` with ``keep_type_history=False``)."""

    def __init__(self, engine: str) -> None:
        super().__init__(
            f"{engine}: built with keep_type_history=False, it keeps no past signal's type "
            "factors and cannot sample type histories (build it with keep_type_history=True "
            "for an action selector that samples the posterior)")
