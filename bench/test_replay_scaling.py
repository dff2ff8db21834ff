"""How ``infer`` scales with the number of signals (issue 12; pytest-benchmark, `make bench`).

No assertions on time. Compare the rows of one run: both models replay linearly (10x the
signals, ~10x the time). ``progress`` has no absorbing type (an ``(S, 1)`` table);
``woodward2009``'s collapsed table keeps only the merge keys within ``PRUNE_NATS`` of its
maximum (collapsed.py, "Pruning"), a few dozen, and the model forgets the others
(``retain_keys``). The engine is built as ``bayesteach infer`` builds it: without type
histories (``keep_type_history=False``), so progress is not stopped at 1,024 signals by the
2 GiB cap. Rows here: woodward2009 2,000 vs 20,000 signals, progress 200 vs 2,000.

Measured once at 2,000 and 20,000 for both (medians of 3, interleaved, 2 loaded cores):
woodward2009 0.50 s and 4.85 s (9.7x; 1.02 s and 49.8 s, 49x, before the pruning), progress
21.5 s and 198 s (9.2x; before, refused at signal 1,025 by the memory cap).
"""

from __future__ import annotations

import pytest

from bayesteach.replay import infer_session
from sessions import wandering_session

#: what ``bayesteach infer`` passes to the collapsed engine (cli.py, ``_engine_options``)
INFER_OPTIONS = {"keep_type_history": False}


@pytest.mark.parametrize("model, n", [("woodward2009", 2000), ("woodward2009", 20000),
                                      ("progress", 200), ("progress", 2000)])
def test_infer_session(benchmark, model: str, n: int):
    session = wandering_session(n)
    report = benchmark.pedantic(
        lambda: infer_session(session, model, engine_options=INFER_OPTIONS), rounds=1)
    assert len(report.signals) == n
