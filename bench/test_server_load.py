"""Frames per second that tabs get from the real server while they press (pytest-benchmark,
`make bench`; the numbers go to ``extra_info``: ``fps_min``, ``fps_median``).

No assertions on rates: the unit tests check only that frames keep flowing
(``tests/web/test_server.py``), and that a slow press never holds up another tab's frames,
which does not depend on the machine. The rates here do: every tab presses once a second,
and a press with the default model (progress-rest, with the info selector's re-plan) costs
tens of milliseconds of a core, so with several tabs on a 2-core machine the tabs' clocks
compete for the cores with the presses. Each row is one 6 s run of the server in a
subprocess, the tabs' clients in this process.
"""

from __future__ import annotations

import statistics

import pytest

from web.conftest import pressing_tabs, run_async, server_process

MEASURE_S = 6.0


@pytest.mark.parametrize("model, tabs", [("woodward2009", 20), ("progress-rest", 1),
                                         ("progress-rest", 4)])
def test_frames_per_second_of_pressing_tabs(benchmark, tmp_path, model: str, tabs: int):
    with server_process(tmp_path / "sessions.db", "--model", model) as (srv, _):
        results = benchmark.pedantic(
            lambda: run_async(pressing_tabs(srv.ws_url, tabs, MEASURE_S), 120), rounds=1)
    rates = [r["fps"] for r in results]
    benchmark.extra_info.update(fps_min=min(rates), fps_median=statistics.median(rates),
                                signals=sum(r["signals"] for r in results))
    assert len(results) == tabs
