"""The examples run."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).parents[1] / "examples"


@pytest.mark.parametrize("script", ["engines_side_by_side.py", "paper_session.py",
                                    "inspect_episode.py"])
def test_example_runs(script, tmp_path):
    before = (EXAMPLES / "paper_session.jsonl").read_bytes()
    r = subprocess.run([sys.executable, str(EXAMPLES / script)], capture_output=True,
                       text=True, timeout=300, cwd=tmp_path, check=False)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip()
    # the example session in the repository is what the script writes
    assert (EXAMPLES / "paper_session.jsonl").read_bytes() == before
