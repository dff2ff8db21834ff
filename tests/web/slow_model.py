"""A model whose every press takes :data:`PRESS_S` of wall time, for the server's concurrency
test: the server runs it by import path (``--model slow_model:SlowPresses``, with this
directory on ``PYTHONPATH``), as it runs any outside model.

The delay is a sleep, which holds no lock and no core: whatever other tabs lose while a press
is under way, they lose to the server's design (a press on the event loop, or in the thread
that ticks the clocks), never to a busy machine.
"""

from __future__ import annotations

import time

from bayesteach.models.progress import ProgressRest

PRESS_S = 1.0
"""Wall time added to every press (the model's ``prepare``)."""


class SlowPresses(ProgressRest):
    """``progress-rest`` whose presses take :data:`PRESS_S` longer."""

    name = "slow-presses"

    def prepare(self, context, observation):
        time.sleep(PRESS_S)
        return super().prepare(context, observation)
