# bayesteach: every target sets up what it needs on a fresh machine.
PY      ?= python3
VENV    := .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed

.PHONY: setup demo test lint bench serve evaluate tune clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

# the browser tests drive Debian's chromium (never a downloaded browser build)
CHROMIUM := /usr/bin/chromium
$(CHROMIUM):
	if [ "$$(id -u)" = 0 ]; then SUDO=; else SUDO=sudo; fi; \
	$$SUDO apt-get update -qq && $$SUDO env DEBIAN_FRONTEND=noninteractive \
	  apt-get install -y -qq --no-install-recommends chromium fonts-dejavu-core >/dev/null

setup: $(STAMP) $(CHROMIUM)

demo: $(STAMP)
	$(BIN)/bayesteach demo --out out

test: $(STAMP) $(CHROMIUM)
	$(BIN)/ruff check src tests bench examples
	$(BIN)/python -m pytest

bench: $(STAMP)
	mkdir -p out
	$(BIN)/bayesteach bench --json out/bench.json --report BENCHMARKS.md
	$(BIN)/python -m pytest bench --benchmark-enable --benchmark-json=out/bench-micro.json -q

evaluate: $(STAMP)
	mkdir -p out
	$(BIN)/bayesteach evaluate --episodes 200 --seed 2026 --workers 2 --json out/eval.json --report EVALUATION.md

tune: $(STAMP)
	mkdir -p out
	$(BIN)/python -m bayesteach.baselines.tuning --episodes 20 --confirm 40 --workers 2 --json out/tuning.json

serve: $(STAMP)
	$(BIN)/bayesteach serve $(SERVE_ARGS)

lint: $(STAMP)
	$(BIN)/ruff check src tests bench examples

clean:
	rm -rf $(VENV) out .pytest_cache .ruff_cache
