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

# about 60 minutes on 2 cores (2026-12-22): the target teachers with every learner (EVALUATION.md), then
# the other human-like teachers and SABL's trainer grid with the default model and counting,
# then the default model against teachers whose own numbers differ from the defaults
# (EVALUATION-robustness.md: how close is "close enough", how often they reward progress,
# their reaction delay, when they stop), then nine teachers written blind to the model, by
# three helpers that never saw it, each set once (EVALUATION-blind.md, EVALUATION-blind3.md)
EVAL_TARGETS := shaping,sabl,sabl:mu=0.3,epsilon=0.2,final-only
EVAL_PEOPLE  := double-tap,stray,late,raising-bar,captures-final,glance
# written blind to the model (teaching/blind.py, blind2.py), run by import path as any outside
# teacher
EVAL_BLIND   := bayesteach.teaching.blind:EagerShaper,bayesteach.teaching.blind:StrictSparse,bayesteach.teaching.blind:ChunkJudge,bayesteach.teaching.blind2:GlancingParent,bayesteach.teaching.blind2:MethodicalEngineer,bayesteach.teaching.blind2:EagerKid
# the third set, written blind by a third helper, run once at 5fc54bc (EVALUATION-blind3.md)
EVAL_BLIND3  := bayesteach.teaching.blind3:ImprovementCoach,bayesteach.teaching.blind3:TiringTeacher,bayesteach.teaching.blind3:FirstTimeUser
EVAL_ROBUST  := shaping,shaping:tolerance_mm=15,shaping:tolerance_mm=45,shaping:tolerance_mm=50,shaping:tolerance_mm=60,shaping:progress_mm=80,shaping:progress_mm=300,shaping:delay_median_s=0.9,shaping:finals_to_stop=1,shaping:finals_to_stop=4,final-only,final-only:tolerance_mm=50,final-only:tolerance_mm=60,final-only:finals_to_stop=4
evaluate: $(STAMP)
	mkdir -p out
	$(BIN)/bayesteach evaluate --algorithms bayes,counting,append,qlearning,tamer \
	  --models progress-rest,progress,woodward2009 --teachers $(EVAL_TARGETS) --episodes 200 --seed 2026 \
	  --max-teaching-s 600 --workers 2 --json out/eval.json --report EVALUATION.md
	$(BIN)/bayesteach evaluate --algorithms bayes,counting --models progress-rest,progress \
	  --teachers $(EVAL_PEOPLE) --sabl-grid --episodes 20 --seed 2026 --max-teaching-s 600 \
	  --workers 2 --json out/eval_people.json --report EVALUATION-people.md
	$(BIN)/bayesteach evaluate --algorithms bayes --teachers $(EVAL_ROBUST) \
	  --episodes 50 --seed 2026 --max-teaching-s 600 --workers 2 \
	  --json out/eval_robustness.json --report EVALUATION-robustness.md
	$(BIN)/bayesteach evaluate --algorithms bayes,counting --models progress-rest,progress \
	  --teachers $(EVAL_BLIND) --episodes 50 --seed 2026 --max-teaching-s 600 --workers 2 \
	  --json out/eval_blind.json --report EVALUATION-blind.md
	$(BIN)/bayesteach evaluate --algorithms bayes,counting --models progress-rest,progress \
	  --teachers $(EVAL_BLIND3) --episodes 50 --seed 2026 --max-teaching-s 600 --workers 2 \
	  --json out/eval_blind3.json --report EVALUATION-blind3.md

tune: $(STAMP)
	mkdir -p out
	$(BIN)/python -m bayesteach.baselines.tuning --episodes 20 --confirm 40 --workers 2 --json out/tuning.json

serve: $(STAMP)
	$(BIN)/bayesteach serve $(SERVE_ARGS)

lint: $(STAMP)
	$(BIN)/ruff check src tests bench examples

clean:
	rm -rf $(VENV) out .pytest_cache .ruff_cache
