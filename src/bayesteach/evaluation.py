"""``bayesteach evaluate``: every learner under every teacher on the same seeded tasks.

The grid is *arms* x teachers x episodes. An arm is a baseline (``counting``, ``append``,
``qlearning``, ``tamer``) or the Bayesian learner with one task model, ``bayes:<model>``
(``--models progress,woodward2009``; ``bayes`` alone means ``bayes`` with every model of
``--models``, by default :data:`bayesteach.models.DEFAULT_MODEL`). Episode ``e`` has the
same task, start layout and teacher generator for every arm and teacher (a *paired*
comparison), all drawn from ``SeedSequence(seed)`` (:func:`episode_setup`):

- child ``(e, 0)``: the task, ``Mov ~ U{0..3}``, ``WRT ~ U({1..3} minus {Mov})``,
  separation ``~ U(150, 900)`` mm;
- child ``(e, 1)``: the start layout (:func:`bayesteach.world.physics.initial`);
- child ``(e, 2)``: the teacher's generator (reaction delays, silences, mistakes);
- child ``(e, 3)``: the robot's seed (action selection, exploration).

Teachers (:func:`parse_teacher_spec`) are registered names (:data:`bayesteach.teaching.
TEACHERS`), import paths ``pkg.mod:Name`` (called as ``Name(task, rng)``), either followed
by ``:key=value,...`` setting number fields of the teacher's ``params_type``:
``sabl:mu=0.5,epsilon=0.2``, ``late:delay_median_s=1.5``, ``pkg.mod:Name:p=1``.
``--sabl-grid`` adds SABL's trainer grid (:data:`SABL_MU` x :data:`SABL_EPSILON`).

Episodes run in ``--workers`` processes (:class:`concurrent.futures.ProcessPoolExecutor`)
or on a Ray cluster (``--backend ray``); results do not depend on the backend or the
number of workers. Per (arm, teacher) the summary row (:func:`summarise`) has:

``success_rate``              the learned task when teaching ends (after the last press
                              and the silence that follows it; at least one press) is
                              right: (Mov, WRT) right *and* the learned separation within
                              50 mm of the true one (no separation: a failure). For the
                              policy learners (qlearning, tamer): (Mov, WRT) right and the
                              greedy policy run 60 s from the start layout ends holding Mov
                              within 50 mm of the target separation from WRT
``pair_rate``                 the (Mov, WRT) half only (the success rate before issue 10)
``median_signals_to_learn``   presses until the learned task is right (by the success
``p90_signals_to_learn``      definition's answer: pair and separation) for good (the first
                              press after which it stays right); an episode that never
                              learns counts as infinitely many, so the median is ``null``
                              (shown as ∞) once half the episodes never learn
``median_teaching_time_s``    until the teacher is satisfied (two final presses) or gives up
                              (``max_teaching_s``, 900 s by default)
``confident_rate``            the learner ended confident (``LearnedTask.confident``; the
``confident_wrong_rate``      baselines never claim to be); and confident but not right
``median_execution_error_mm`` ``|dist(Mov, WRT) - d|`` of the true task after executing the
                              learned task (policy learners: their greedy policy) from the
                              start layout, over the episodes that could be executed
                              (``executable_rate``)

and ``correct_rate`` (the answer right, for the policy learners read from the rollout),
``median_pair_signals_to_learn``, ``completion_rate``, ``median_signals``,
``give_up_rate``, ``mistakes`` (mean mistaken presses per episode), ``success_ci95``
(Wilson interval).

The report (``--report``) has the tables, the paired comparisons of every ``bayes:<model>``
with every other arm, learning curves (``docs/eval_curves.png``) and the command.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import math
import platform
import shlex
import subprocess
import sys
import textwrap
import time
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "ROW_KEYS",
    "SABL_EPSILON",
    "SABL_MU",
    "EvalConfig",
    "Job",
    "analyse",
    "breakdown",
    "episode_lines",
    "episode_setup",
    "failed_episodes",
    "git_commit",
    "jobs_for",
    "learning_curves",
    "main_evaluate",
    "markdown_table",
    "paired",
    "parse_teacher_spec",
    "plot_curves",
    "register",
    "reproduce_episode",
    "run_episode_job",
    "run_grid",
    "run_job",
    "sabl_grid",
    "session_file_name",
    "split_arm",
    "split_teachers",
    "summarise",
    "wilson",
    "write_report",
]

log = logging.getLogger(__name__)

ROW_KEYS = ("algorithm", "teacher", "episodes", "success_rate", "pair_rate",
            "median_signals_to_learn", "median_teaching_time_s", "confident_rate",
            "confident_wrong_rate", "median_execution_error_mm")

#: SABL's trainers (Loftin et al. 2016): silence mu in 0.1-0.8, mistakes epsilon 0.01-0.3
SABL_MU = (0.1, 0.3, 0.5, 0.8)
SABL_EPSILON = (0.01, 0.1, 0.3)


# --------------------------------------------------------------------------------------
# Arms and teacher specs
# --------------------------------------------------------------------------------------


def split_arm(arm: str) -> tuple[str, str | None]:
    """``"bayes:progress"`` -> ``("bayes", "progress")``; ``"counting"`` -> ``("counting",
    None)``. The model may be an import path: ``"bayes:pkg.mod:Name"``."""
    name, sep, model = arm.partition(":")
    return (name, model) if sep else (arm, None)


def parse_teacher_spec(spec: str) -> tuple[str, tuple[tuple[str, str], ...]]:
    """A teacher spec ``NAME[:key=value,...]`` as ``(NAME, ((key, value), ...))``.

    ``NAME`` is a registered teacher or an import path ``pkg.mod:Name``; the values are
    left as text (:meth:`EvalConfig.teacher_params` converts and validates them).

    Raises
    ------
    ValueError
        One line naming the spec and what is wrong with it.
    """
    from .teaching import TEACHERS

    spec = spec.strip()
    head, sep, tail = spec.rpartition(":")
    if not sep or ("=" not in tail and head not in TEACHERS):
        return spec, ()           # a plain name or an import path pkg.mod:Name
    if not head:
        raise ValueError(f"bad teacher spec {spec!r}: expected NAME[:key=value,...]")
    items = []
    for item in tail.split(","):
        key, eq, value = (x.strip() for x in item.partition("="))
        if not eq or not key.isidentifier() or not value:
            raise ValueError(f"bad teacher spec {spec!r}: {item.strip()!r} is not key=value "
                             "(expected NAME[:key=value,...])")
        if key in dict(items):
            raise ValueError(f"bad teacher spec {spec!r}: {key!r} given twice")
        items.append((key, value))
    return head.strip(), tuple(items)


def split_teachers(text: str) -> tuple[str, ...]:
    """The command line's ``--teachers``: specs separated by commas.

    A comma also separates a spec's ``key=value`` items, so an item without a ``:`` that
    contains ``=`` continues the spec before it: ``"shaping,sabl:mu=0.1,epsilon=0.01"`` is
    ``("shaping", "sabl:mu=0.1,epsilon=0.01")``.
    """
    out: list[str] = []
    for tok in (t.strip() for t in text.split(",")):
        if not tok:
            continue
        if "=" in tok and ":" not in tok:
            if not out or ":" not in out[-1]:
                raise ValueError(f"bad teacher spec {tok!r}: key=value must follow "
                                 "NAME: (e.g. sabl:mu=0.5,epsilon=0.2)")
            out[-1] += "," + tok
        else:
            out.append(tok)
    return tuple(out)


def sabl_grid(mus: Sequence[float] = SABL_MU,
              epsilons: Sequence[float] = SABL_EPSILON) -> tuple[str, ...]:
    """The teacher specs of SABL's trainer grid: ``sabl:mu=M,epsilon=E`` for every pair."""
    return tuple(f"sabl:mu={m:g},epsilon={e:g}" for m in mus for e in epsilons)


def _with_delay(params: Any, delay: float) -> Any:
    """``params`` with the common reaction delay replaced by ``delay``.

    Only a ``delay_median_s`` at the common default (``ButtonParams``, 0.35 s) is replaced,
    in ``params`` or its ``shaping``: a teacher whose own delay differs (``late``) keeps it.
    """
    from .teaching.teachers import ButtonParams

    if not dataclasses.is_dataclass(params):
        return params
    names = {f.name for f in dataclasses.fields(params)}
    if "delay_median_s" in names:
        if params.delay_median_s == ButtonParams.delay_median_s:
            return dataclasses.replace(params, delay_median_s=delay)
        return params
    if "shaping" in names:
        return dataclasses.replace(params, shaping=_with_delay(params.shaping, delay))
    return params


def _number(spec: str, ptype: type, key: str, default: Any, text: str) -> int | float:
    if isinstance(default, bool) or not isinstance(default, int | float):
        raise ValueError(f"teacher spec {spec!r}: {ptype.__name__}.{key} is not a number "
                         "parameter")
    try:
        return int(text) if isinstance(default, int) else float(text)
    except ValueError:
        kind = "an int" if isinstance(default, int) else "a number"
        raise ValueError(f"teacher spec {spec!r}: {key} must be {kind}, got {text!r}") \
            from None


# --------------------------------------------------------------------------------------
# Configuration and the seeded grid
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class EvalConfig:
    """One evaluation grid (validated; every field is a CLI option).

    Parameters
    ----------
    algorithms : tuple of str
        Registered names (:data:`bayesteach.baselines.ALGORITHMS`); ``bayes`` stands for
        ``bayes:<model>`` for every model of ``models``; ``bayes:<model>`` names one.
    teachers : tuple of str
        Teacher specs (:func:`parse_teacher_spec`): registered names, import paths, either
        with ``:key=value,...``.
    models : tuple of str, optional
        The Bayesian learner's task models (registered names or import paths); default
        ``(DEFAULT_MODEL,)``.
    episodes : int
        Episodes per (arm, teacher).
    seed : int
        Root of every random draw.
    noisy_epsilon, noisy_mu : float
        The noisy teacher's mistake and silence probabilities (``NoisyParams``).
    delay_median_s : float
        The median reaction delay of every registered teacher built on the common
        0.35 s (all but ``late``; :func:`_with_delay`).
    max_teaching_s : float
        A session ends here if the teacher is not satisfied.
    """

    algorithms: tuple[str, ...] = ("bayes", "counting", "append", "qlearning", "tamer")
    teachers: tuple[str, ...] = ("shaping", "final-only", "noisy")
    models: tuple[str, ...] | None = None
    episodes: int = 100
    seed: int = 2026
    noisy_epsilon: float = 0.1
    noisy_mu: float = 0.0
    delay_median_s: float = 0.35
    max_teaching_s: float = 900.0

    def __post_init__(self) -> None:
        from .baselines import ALGORITHMS
        from .models import DEFAULT_MODEL, MODELS
        from .teaching import TEACHERS

        if self.models is None:
            object.__setattr__(self, "models", (DEFAULT_MODEL,))
        object.__setattr__(self, "algorithms", tuple(self.algorithms))
        object.__setattr__(self, "teachers", tuple(t.strip() for t in self.teachers))
        object.__setattr__(self, "models", tuple(self.models))
        if not self.algorithms or not self.teachers or not self.models:
            raise ValueError("algorithms, teachers and models must not be empty")
        for m in self.models:
            MODELS[m]                 # KeyError listing the valid names
        for name in self.algorithms:
            base, model = split_arm(name)
            ALGORITHMS[base]          # KeyError listing the valid names
            if model is not None:
                if ALGORITHMS[base].learner_type is not None:
                    raise ValueError(f"algorithm {name!r}: only bayes takes a model")
                MODELS[model]
        for what, names in (("algorithm", self.arms), ("teacher", self.teachers),
                            ("model", self.models)):
            dup = sorted({n for n in names if names.count(n) > 1})
            if dup:
                raise ValueError(f"{what} {dup[0]!r} given twice")
        if isinstance(self.episodes, bool) or not isinstance(self.episodes, int) \
                or not 1 <= self.episodes <= MAX_EPISODES:
            raise ValueError(f"episodes must be an int in 1..{MAX_EPISODES:,}, "
                             f"got {self.episodes!r}")
        n_jobs = self.episodes * len(self.arms) * len(self.teachers)
        if n_jobs > MAX_JOBS:
            raise ValueError(f"episodes: {self.episodes:,} per cell x {len(self.arms)} arms x "
                             f"{len(self.teachers)} teachers = {n_jobs:,} episodes, over the "
                             f"limit of {MAX_JOBS:,}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"seed must be an int >= 0, got {self.seed!r}")
        if not (isinstance(self.max_teaching_s, int | float)
                and 0 < self.max_teaching_s <= MAX_TEACHING_S):
            raise ValueError(f"max_teaching_s must be in (0, {MAX_TEACHING_S:g}] s, "
                             f"got {self.max_teaching_s!r}")
        self.teacher_params("noisy")   # validates epsilon, mu, delay (naming the bad one)
        for spec in self.teachers:
            TEACHERS[parse_teacher_spec(spec)[0]]   # KeyError: unknown name / bad path
            self.teacher_params(spec)

    @property
    def arms(self) -> tuple[str, ...]:
        """The grid's rows: ``bayes`` expanded to ``bayes:<model>`` per model, in order."""
        out: list[str] = []
        for a in self.algorithms:
            out += [f"bayes:{m}" for m in self.models] if a == "bayes" else [a]
        return tuple(out)

    def teacher_params(self, spec: str) -> Any:
        """The parameters of teacher ``spec`` in this grid (None: call it without any).

        A registered teacher gets its ``params_type()`` with this grid's reaction delay
        (and, ``noisy``, its epsilon and mu), then the spec's ``key=value`` fields. An
        import-path teacher is called as ``factory(task, rng)`` unless the spec sets
        fields of its (dataclass) ``params_type``.
        """
        from .teaching import TEACHERS

        name, items = parse_teacher_spec(spec)
        factory = TEACHERS[name]
        ptype = getattr(factory, "params_type", None)
        registered = name in TEACHERS
        if not items and not registered:
            return None
        if ptype is None or not dataclasses.is_dataclass(ptype):
            if not items:
                return None
            raise ValueError(f"teacher spec {spec!r}: teacher {name!r} has no parameter "
                             "dataclass (params_type)")
        try:
            params = ptype()
            if registered:
                if name == "noisy":
                    params = dataclasses.replace(params, epsilon=self.noisy_epsilon,
                                                 mu=self.noisy_mu)
                params = _with_delay(params, self.delay_median_s)
            if items:
                fields = {f.name: f for f in dataclasses.fields(ptype)}
                conv = {}
                for key, text in items:
                    if key not in fields:
                        valid = ", ".join(f.name for f in fields.values()
                                          if _is_number(getattr(params, f.name)))
                        raise ValueError(f"teacher spec {spec!r}: {ptype.__name__} has no "
                                         f"parameter {key!r}; number parameters: {valid}")
                    conv[key] = _number(spec, ptype, key, getattr(params, key), text)
                params = dataclasses.replace(params, **conv)
        except (TypeError, ValueError) as exc:
            msg = " ".join(str(exc).split())
            raise ValueError(msg if msg.startswith("teacher spec") else
                             f"teacher spec {spec!r}: {msg}") from None
        return params

    def make_teacher(self, spec: str, task: Any, rng: np.random.Generator) -> Any:
        """Teacher ``spec`` for ``task``: ``factory(task, rng[, params=...])``."""
        from .teaching import TEACHERS

        factory = TEACHERS[parse_teacher_spec(spec)[0]]
        params = self.teacher_params(spec)
        return factory(task, rng) if params is None else factory(task, rng, params=params)

    def to_json(self) -> dict[str, Any]:
        return {**dataclasses.asdict(self), "arms": list(self.arms)}


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _child(seed: int, *key: int) -> np.random.SeedSequence:
    """``SeedSequence(seed).spawn(...)[key[0]].spawn(...)[key[1]]...``, without state."""
    return np.random.SeedSequence(seed, spawn_key=tuple(key))


def episode_setup(seed: int, episode: int, world_params: Any = None) -> tuple[Any, Any, int]:
    """Episode ``episode``'s ``(task, start layout, robot seed)`` (module docstring).

    The same for every algorithm and teacher: the grid is paired.
    """
    from .task import Task
    from .world.physics import WorldParams, initial

    wp = world_params if world_params is not None else WorldParams()
    rng = np.random.default_rng(_child(seed, episode, 0))
    mov = int(rng.integers(0, 4))
    wrt = int(rng.choice([w for w in (1, 2, 3) if w != mov]))
    task = Task(mov, wrt, float(rng.uniform(150.0, 900.0)))
    layout = initial(wp, np.random.default_rng(_child(seed, episode, 1)))
    robot_seed = int(_child(seed, episode, 3).generate_state(1)[0])
    return task, layout, robot_seed


@dataclass(frozen=True)
class Job:
    """One episode of the grid (picklable: it crosses process boundaries).

    ``algorithm`` is an arm (``"counting"``, ``"bayes:progress"``), ``teacher`` a spec.
    """

    algorithm: str
    teacher: str
    episode: int
    config: EvalConfig
    params: Any = None            # the algorithm's parameters (None: its defaults)


def jobs_for(cfg: EvalConfig, params: dict[str, Any] | None = None) -> list[Job]:
    """Every episode of the grid, arm-major (``params`` by algorithm name)."""
    params = params or {}
    return [Job(a, t, e, cfg, params.get(split_arm(a)[0])) for a in cfg.arms
            for t in cfg.teachers for e in range(cfg.episodes)]


def run_episode_job(job: Job) -> Any:
    """Run one episode of the grid: its :class:`~bayesteach.baselines.EpisodeResult` (for
    the Bayesian learner, with the teaching ``session``)."""
    from .baselines import ALGORITHMS

    cfg = job.config
    task, layout, robot_seed = episode_setup(cfg.seed, job.episode)
    teacher = cfg.make_teacher(job.teacher, task,
                               np.random.default_rng(_child(cfg.seed, job.episode, 2)))
    base, model = split_arm(job.algorithm)
    return ALGORITHMS[base].run(teacher, task, robot_seed, world=layout, params=job.params,
                                model=model, max_teaching_s=cfg.max_teaching_s)


def run_job(job: Job) -> dict[str, Any]:
    """Run one episode; its JSON record (``EpisodeResult.to_json`` plus ``episode``), with
    ``algorithm`` the arm and ``teacher`` the spec."""
    res = run_episode_job(job)
    return {"episode": job.episode, **res.to_json(), "algorithm": job.algorithm,
            "teacher": job.teacher}


def session_file_name(arm: str, teacher: str, episode: int) -> str:
    """The file :func:`reproduce_episode` writes a session to: ``<arm>__<teacher>__ep<N>
    .jsonl``, every character but letters, digits, ``-``, ``_``, ``.`` and ``=`` made ``_``."""
    def safe(text: str) -> str:
        return "".join(c if c.isalnum() or c in "-_.=" else "_" for c in text)

    return f"{safe(arm)}__{safe(teacher)}__ep{episode}.jsonl"


def reproduce_episode(cfg: EvalConfig, episode: int, sessions: Path | None = None,
                      params: dict[str, Any] | None = None) -> list[dict[str, Any]]:
    """Episode ``episode`` of every (arm, teacher) cell of ``cfg``, as the grid runs it.

    The same task, room, teacher generator and robot seed as in ``run_grid`` (module
    docstring): the records are those of the full run, to the last digit on the same
    machine and packages (report's setup line). With ``sessions``
    (a directory), each Bayesian arm's teaching session is written there as a session file
    (:func:`session_file_name`), for ``bayesteach infer``, the page's replay, or the store.
    Each record gets ``session_file`` (None for the baselines).
    """
    from .session import write_session

    if isinstance(episode, bool) or not isinstance(episode, int) or episode < 0:
        raise ValueError(f"episode must be an int >= 0, got {episode!r}")
    params = params or {}
    out = []
    for arm in cfg.arms:
        for spec in cfg.teachers:
            job = Job(arm, spec, episode, cfg, params.get(split_arm(arm)[0]))
            res = run_episode_job(job)
            path = None
            if sessions is not None and res.session is not None:
                sessions.mkdir(parents=True, exist_ok=True)
                path = sessions / session_file_name(arm, spec, episode)
                write_session(res.session, path)
            out.append({"episode": episode, **res.to_json(), "algorithm": arm,
                        "teacher": spec, "session_file": None if path is None else str(path)})
    return out


def episode_lines(records: Sequence[dict[str, Any]]) -> list[str]:
    """One line per record of :func:`reproduce_episode`: truth, answer, right or not."""
    lines = []
    for r in records:
        t, lt = r["task"], r["learned"]
        d = "?" if lt["distance_mm"] is None else f"{lt['distance_mm']:.0f} mm"
        verdict = "right" if r["success"] else ("pair right" if r["pair_correct"]
                                                else "wrong")
        line = (f"{r['algorithm']} / {r['teacher']} / episode {r['episode']}: truth "
                f"({t['mov']}, {t['wrt']}, {t['distance_mm']:.0f} mm), learned "
                f"({lt['mov']}, {lt['wrt']}, {d}) {verdict}, {r['signals']} presses, "
                f"{r['teaching_time_s']:.1f} s")
        if r.get("session_file"):
            line += f"; session {r['session_file']}"
        lines.append(line)
    return lines


# --------------------------------------------------------------------------------------
# Running the grid: processes or Ray
# --------------------------------------------------------------------------------------


def _progress(total: int, enabled: bool):
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    return Progress(TextColumn("[bold]evaluate"), BarColumn(), MofNCompleteColumn(),
                    TimeElapsedColumn(), TextColumn("eta"), TimeRemainingColumn(),
                    TextColumn("{task.description}"), disable=not enabled,
                    console=None, transient=False)


def run_grid(jobs: Sequence[Job], *, workers: int = 1, backend: str = "local",
             address: str | None = None, progress: bool = False,
             on_result: Callable[[dict[str, Any]], None] | None = None) -> list[dict[str, Any]]:
    """Run every job; the records in the order of ``jobs`` (independent of the backend).

    Parameters
    ----------
    jobs : sequence of Job
    workers : int
        Processes (``local``; 1: in this process) or CPUs for a local Ray (``ray``).
    backend : {"local", "ray"}
    address : str, optional
        Ray cluster address (``ray.init(address)``); None starts a local Ray.
    progress : bool
        Show a progress bar on the terminal (stderr).
    on_result : callable, optional
        Called with every record as it arrives (any order).
    """
    if backend not in ("local", "ray"):
        raise ValueError(f"backend must be 'local' or 'ray', got {backend!r}")
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers must be an int >= 1, got {workers!r}")
    if address is not None and backend != "ray":
        raise ValueError("address applies to backend 'ray' only")
    out: list[dict[str, Any] | None] = [None] * len(jobs)
    with _progress(len(jobs), progress) as bar:
        task = bar.add_task("", total=len(jobs))

        def done(i: int, rec: dict[str, Any]) -> None:
            out[i] = rec
            bar.update(task, advance=1, description=f"{rec['algorithm']}/{rec['teacher']}")
            if on_result is not None:
                on_result(rec)

        if backend == "ray":
            _run_ray(jobs, workers, address, done)
        elif workers == 1:
            for i, job in enumerate(jobs):
                done(i, run_job(job))
        else:
            with ProcessPoolExecutor(max_workers=workers) as pool:
                futures = {pool.submit(run_job, job): i for i, job in enumerate(jobs)}
                for fut in as_completed(futures):
                    done(futures[fut], fut.result())
    return [r for r in out if r is not None]


def _run_ray(jobs: Sequence[Job], workers: int, address: str | None,
             done: Callable[[int, dict[str, Any]], None]) -> None:
    try:
        import ray
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise RuntimeError("backend 'ray' needs Ray: pip install 'bayesteach[ray]'") from exc
    started = not ray.is_initialized()
    if started:
        if address is None:
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False,
                     configure_logging=False)
        else:
            ray.init(address=address, log_to_driver=False, configure_logging=False)
    try:
        remote = ray.remote(num_cpus=1)(run_job)
        refs = {remote.remote(job): i for i, job in enumerate(jobs)}
        pending = list(refs)
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            for ref in ready:
                done(refs[ref], ray.get(ref))
    finally:
        if started:
            ray.shutdown()


# --------------------------------------------------------------------------------------
# Summaries
# --------------------------------------------------------------------------------------


def _median(values: Iterable[float]) -> float | None:
    a = np.asarray(list(values), dtype=float)
    return None if a.size == 0 else float(np.median(a))


def _quantile(values: Iterable[float], q: float) -> float | None:
    """The inverted-CDF quantile: the smallest observed ``x`` with ``F(x) >= q``.

    An observed value, so with never-learned episodes as ``inf`` the median is ``inf``
    exactly when more than half of them never learned (p90: more than a tenth).
    """
    a = np.asarray(list(values), dtype=float)
    return None if a.size == 0 else float(np.quantile(a, q, method="inverted_cdf"))


def _finite_or_none(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else x


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval of a proportion ``k / n``."""
    if n == 0:
        return (0.0, 1.0)
    p = k / n
    den = 1 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return (max(0.0, mid - half), min(1.0, mid + half))


def _stl(r: dict[str, Any], key: str = "signals_to_learn") -> float:
    return math.inf if r[key] is None else r[key]


def summarise(records: Sequence[dict[str, Any]], algorithms: Sequence[str] | None = None,
              teachers: Sequence[str] | None = None) -> list[dict[str, Any]]:
    """One row per (arm, teacher) (module docstring), in the given order."""
    algorithms = list(algorithms or dict.fromkeys(r["algorithm"] for r in records))
    teachers = list(teachers or dict.fromkeys(r["teacher"] for r in records))
    rows = []
    for a in algorithms:
        for t in teachers:
            rs = [r for r in records if r["algorithm"] == a and r["teacher"] == t]
            n = len(rs)
            if n == 0:
                continue
            stl = [_stl(r) for r in rs]
            pstl = [_stl(r, "pair_signals_to_learn") for r in rs]
            errs = [r["execution_error_mm"] for r in rs if r["execution_error_mm"] is not None]
            k = sum(r["success"] for r in rs)
            rows.append({
                "algorithm": a, "teacher": t, "episodes": n,
                "success_rate": k / n,
                "success_ci95": list(wilson(k, n)),
                "pair_rate": sum(r["pair_correct"] for r in rs) / n,
                "correct_rate": sum(r["correct"] for r in rs) / n,
                "completion_rate": sum(r["completed"] for r in rs) / n,
                "median_signals_to_learn": _finite_or_none(_quantile(stl, 0.5)),
                "p90_signals_to_learn": _finite_or_none(_quantile(stl, 0.9)),
                "median_pair_signals_to_learn": _finite_or_none(_quantile(pstl, 0.5)),
                "learned_rate": sum(math.isfinite(s) for s in stl) / n,
                "median_signals": _median(r["signals"] for r in rs),
                "median_teaching_time_s": _median(r["teaching_time_s"] for r in rs),
                "confident_rate": sum(r["confident"] for r in rs) / n,
                "confident_wrong_rate": sum(r["confident"] and not r["correct"]
                                            for r in rs) / n,
                "median_execution_error_mm": _median(errs),
                "executable_rate": len(errs) / n,
                "give_up_rate": sum(r["gave_up"] for r in rs) / n,
                "mistakes": float(np.mean([r["mistakes"] for r in rs])),
                "presses_per_min": 60.0 * sum(r["signals"] for r in rs)
                / max(sum(r["teaching_time_s"] for r in rs), 1e-9),
                "policy": bool(rs[0]["policy"]),
            })
    return rows


def breakdown(records: Sequence[dict[str, Any]], algorithms: Sequence[str],
              teachers: Sequence[str]) -> list[dict[str, Any]]:
    """Per (arm, teacher): success for ``Mov = 0`` and ``Mov >= 1`` tasks, the median
    signals to learn among the episodes that learned, and why the others failed.

    Failure classes (not a success after at least one press): ``mov0_lock`` (true
    Mov >= 1, learned Mov = 0), ``wrong_mov`` (any other wrong Mov), ``wrong_wrt`` (Mov
    right, WRT wrong), ``wrong_distance`` ((Mov, WRT) right but the separation more than
    50 mm off or not learned; policy learners: the policy did not perform the task);
    ``no_press``: the teacher never pressed.
    """
    rows = []
    for a in algorithms:
        for t in teachers:
            rs = [r for r in records if r["algorithm"] == a and r["teacher"] == t]
            if not rs:
                continue
            m0 = [r["success"] for r in rs if r["task"]["mov"] == 0]
            m1 = [r["success"] for r in rs if r["task"]["mov"] != 0]
            stl = [r["signals_to_learn"] for r in rs if r["signals_to_learn"] is not None]
            wrong = [r for r in rs if not r["success"] and r["signals"] > 0]
            lock = [r for r in wrong if r["task"]["mov"] >= 1 and r["learned"]["mov"] == 0]
            wmov = [r for r in wrong if r["learned"]["mov"] != r["task"]["mov"]]
            wpair = [r for r in wrong if not r["pair_correct"]]
            rows.append({
                "algorithm": a, "teacher": t,
                "episodes_mov0": len(m0), "success_mov0": float(np.mean(m0)) if m0 else None,
                "episodes_mov": len(m1), "success_mov": float(np.mean(m1)) if m1 else None,
                "learned": len(stl),
                "median_signals_to_learn_if_learned": _median(stl),
                "no_press": sum(r["signals"] == 0 for r in rs),
                "mov0_lock": len(lock), "wrong_mov": len(wmov) - len(lock),
                "wrong_wrt": len(wpair) - len(wmov),
                "wrong_distance": len(wrong) - len(wpair),
            })
    return rows


def paired(records: Sequence[dict[str, Any]], teachers: Sequence[str], others: Sequence[str],
           reference: str = "bayes") -> list[dict[str, Any]]:
    """``reference`` against each other arm on the same episodes, per teacher.

    ``both`` / ``only_reference`` / ``only_other``: episodes that succeed with both, only
    the reference, only the other, and ``p_value``, the exact two-sided sign test on the
    last two (:func:`bayesteach.compare.sign_test_p`: how often a split at least that
    uneven comes by chance when neither is better). On the episodes where *both* learned
    (finite signals to learn): their number, each one's median signals to learn there, and
    in how many the reference needed fewer / more signals.
    """
    from .compare import sign_test_p

    rows = []
    for t in teachers:
        ref = {r["episode"]: r for r in records if r["algorithm"] == reference
               and r["teacher"] == t}
        for a in others:
            oth = {r["episode"]: r for r in records if r["algorithm"] == a and r["teacher"] == t}
            eps = sorted(set(ref) & set(oth))
            if a == reference or not eps:
                continue
            both = [e for e in eps if ref[e]["signals_to_learn"] is not None
                    and oth[e]["signals_to_learn"] is not None]
            sr = [ref[e]["signals_to_learn"] for e in both]
            so = [oth[e]["signals_to_learn"] for e in both]
            only_ref = sum(ref[e]["success"] and not oth[e]["success"] for e in eps)
            only_oth = sum(oth[e]["success"] and not ref[e]["success"] for e in eps)
            rows.append({
                "teacher": t, "reference": reference, "algorithm": a, "episodes": len(eps),
                "both": sum(ref[e]["success"] and oth[e]["success"] for e in eps),
                "only_reference": only_ref, "only_other": only_oth,
                "p_value": sign_test_p(only_ref, only_oth),
                "both_learned": len(both),
                "median_signals_to_learn_reference": _median(sr),
                "median_signals_to_learn_other": _median(so),
                "reference_fewer": sum(x < y for x, y in zip(sr, so, strict=True)),
                "reference_more": sum(x > y for x, y in zip(sr, so, strict=True)),
            })
    return rows


def paired_all(records: Sequence[dict[str, Any]], arms: Sequence[str],
               teachers: Sequence[str]) -> list[dict[str, Any]]:
    """Every ``bayes`` arm against every baseline and every later ``bayes`` arm, teacher-major."""
    refs = [a for a in arms if split_arm(a)[0] == "bayes"]
    rows = []
    for t in teachers:
        for i, ref in enumerate(refs):
            others = [a for a in arms if a not in refs[:i + 1]]
            rows += paired(records, [t], others, reference=ref)
    return rows


def learning_curves(records: Sequence[dict[str, Any]], algorithm: str, teacher: str,
                    max_signals: int) -> tuple[np.ndarray, np.ndarray]:
    """``(right, learned)``, each ``(max_signals + 1,)``: after ``n`` presses, the fraction of
    episodes whose answer is right (pair and separation within 50 mm), and whose answer is
    right for good (signals to learn ``<= n``). An episode that ended with fewer presses
    keeps its last answer; ``n = 0`` is 0 (nothing taught yet)."""
    rs = [r for r in records if r["algorithm"] == algorithm and r["teacher"] == teacher]
    right = np.zeros(max_signals + 1)
    learned = np.zeros(max_signals + 1)
    if not rs:
        return right, learned
    for r in rs:
        flags = r["correct_after"]
        stl = r["signals_to_learn"]
        for n in range(1, max_signals + 1):
            if flags:
                right[n] += flags[min(n, len(flags)) - 1]
            learned[n] += stl is not None and stl <= n
    return right / len(rs), learned / len(rs)


# --------------------------------------------------------------------------------------
# Report
# --------------------------------------------------------------------------------------

_COLORS = {"counting": "#1f77b4", "append": "#2ca02c", "qlearning": "#9467bd",
           "tamer": "#ff7f0e"}
_BAYES_COLORS = ("#d62728", "#8c564b", "#e377c2", "#bcbd22", "#17becf", "#7f7f7f")


def _colors(arms: Sequence[str]) -> dict[str, str | None]:
    bayes = [a for a in arms if split_arm(a)[0] == "bayes"]
    return {a: _BAYES_COLORS[bayes.index(a) % len(_BAYES_COLORS)] if a in bayes
            else _COLORS.get(a) for a in arms}


def plot_curves(records: Sequence[dict[str, Any]], algorithms: Sequence[str],
                teachers: Sequence[str], max_signals: int = 40, ncols: int = 4):
    """The learning curves figure (a matplotlib ``Figure``, Agg): a panel per teacher.

    Per arm, solid: the fraction learned for good by *n* presses; dotted: the fraction
    whose answer is right after *n* presses.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    ncols = max(1, min(ncols, len(teachers)))
    nrows = math.ceil(len(teachers) / ncols)
    fig = Figure(figsize=(4.6 * ncols, 3.8 * nrows + 1.2), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, sharex=True, sharey=True, squeeze=False)
    x = np.arange(max_signals + 1)
    colors = _colors(algorithms)
    for c, t in enumerate(teachers):
        ax = axes[c // ncols, c % ncols]
        for a in algorithms:
            right, learned = learning_curves(records, a, t, max_signals)
            bayes = split_arm(a)[0] == "bayes"
            ax.plot(x, learned, color=colors[a], lw=2.6 if bayes else 1.8, label=a,
                    drawstyle="steps-post")
            ax.plot(x, right, color=colors[a], lw=1.0, ls=":", drawstyle="steps-post")
        ax.set_title(f"teacher: {t}", fontsize=11)
        ax.set_ylim(-0.02, 1.02)
        ax.set_xlim(0, max_signals)
        ax.grid(alpha=0.3)
        ax.tick_params(labelsize=9)
    for c in range(len(teachers), nrows * ncols):
        axes[c // ncols, c % ncols].set_visible(False)
    for r in range(nrows):
        axes[r, 0].set_ylabel("fraction of episodes", fontsize=10)
    for c in range(ncols):
        axes[nrows - 1, c].set_xlabel("signals (presses)", fontsize=10)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=min(len(algorithms), 6),
               fontsize=10, frameon=False)
    n = len({r["episode"] for r in records})
    fig.suptitle(f"Learning curves ({n} paired episodes per cell): solid, learned for good "
                 "(signals to learn ≤ n); dotted, right after n signals", fontsize=12)
    return fig


def _fmt(v: Any, kind: str = "") -> str:
    if v is None:
        return "∞" if kind == "signals" else "—"
    if kind == "pct":
        return f"{100 * v:.0f} %"
    if kind == "ci":
        return f"{100 * v[0]:.0f}-{100 * v[1]:.0f}"
    if kind == "signals":
        return f"{v:g}"
    return f"{v:.0f}"


def markdown_table(rows: Sequence[dict[str, Any]]) -> str:
    head = ("| algorithm | teacher | episodes | success | 95 % CI | (Mov, WRT) right | "
            "completed | median signals to learn | p90 | median signals to learn (Mov, WRT) "
            "| median signals | median teaching time (s) | confident | confident, wrong | "
            "median execution error (mm) | executable | teacher gave up | mistaken presses |")
    sep = "|" + "|".join(["---"] * (head.count("|") - 1)) + "|"
    lines = [head, sep]
    for r in rows:
        lines.append("| " + " | ".join([
            r["algorithm"], r["teacher"], str(r["episodes"]),
            _fmt(r["success_rate"], "pct"), _fmt(r["success_ci95"], "ci"),
            _fmt(r["pair_rate"], "pct"), _fmt(r["completion_rate"], "pct"),
            _fmt(r["median_signals_to_learn"], "signals"),
            _fmt(r["p90_signals_to_learn"], "signals"),
            _fmt(r["median_pair_signals_to_learn"], "signals"),
            _fmt(r["median_signals"], "signals"),
            _fmt(r["median_teaching_time_s"]),
            _fmt(r["confident_rate"], "pct"), _fmt(r["confident_wrong_rate"], "pct"),
            _fmt(r["median_execution_error_mm"]),
            _fmt(r["executable_rate"], "pct"), _fmt(r["give_up_rate"], "pct"),
            f"{r['mistakes']:.1f}",
        ]) + " |")
    return "\n".join(lines)


def teacher_tables(rows: Sequence[dict[str, Any]], arms: Sequence[str],
                   teachers: Sequence[str]) -> str:
    """Two teacher x arm tables: success (pair rate); median presses to learn and teaching
    time."""
    cell = {(r["teacher"], r["algorithm"]): r for r in rows}
    head = "| teacher | " + " | ".join(arms) + " |"
    sep = "|" + "|".join(["---"] * (len(arms) + 1)) + "|"
    out1, out2 = [head, sep], [head, sep]
    for t in teachers:
        c1, c2 = [], []
        for a in arms:
            r = cell.get((t, a))
            if r is None:
                c1.append("")
                c2.append("")
                continue
            c1.append(f"{_fmt(r['success_rate'], 'pct')} ({_fmt(r['pair_rate'], 'pct')})")
            c2.append(f"{_fmt(r['median_signals_to_learn'], 'signals')} · "
                      f"{_fmt(r['median_teaching_time_s'])} s")
        out1.append(f"| {t} | " + " | ".join(c1) + " |")
        out2.append(f"| {t} | " + " | ".join(c2) + " |")
    return ("**Success** (in brackets: **(Mov, WRT) right**, the pair rate)\n\n"
            + "\n".join(out1)
            + "\n\n**Median signals to learn · median teaching time**\n\n" + "\n".join(out2))


def failed_episodes(records: Sequence[dict[str, Any]], arms: Sequence[str],
                    teachers: Sequence[str], limit: int = 40) -> str:
    """Per Bayesian arm and teacher, the episodes that did not succeed (a Markdown list;
    at most ``limit`` numbers a cell), for ``evaluate --episode N``."""
    lines = []
    for arm in arms:
        if split_arm(arm)[0] != "bayes":
            continue
        for teacher in teachers:
            cell = [r for r in records if r["algorithm"] == arm and r["teacher"] == teacher]
            if not cell:
                continue
            bad = sorted(r["episode"] for r in cell if not r["success"])
            shown = ", ".join(str(e) for e in bad[:limit])
            more = f", and {len(bad) - limit} more" if len(bad) > limit else ""
            lines.append(f"- `{arm}`, `{teacher}`: {len(bad)} of {len(cell)}"
                         + (f": {shown}{more}" if bad else ""))
    return "\n".join(lines)


def _pct(v: float | None) -> str:
    return "—" if v is None else f"{100 * v:.0f} %"


def breakdown_table(rows: Sequence[dict[str, Any]], summary: Sequence[dict[str, Any]]) -> str:
    rate = {(r["algorithm"], r["teacher"]): r["presses_per_min"] for r in summary}
    out = ["| algorithm | teacher | success, Mov = 0 | success, Mov ≥ 1 | presses per minute | "
           "learned | median signals to learn, if learned | no press | wrong: Mov = 0 read "
           "for Mov ≥ 1 | wrong: other Mov | wrong: WRT | wrong: separation |",
           "|" + "|".join(["---"] * 12) + "|"]
    for r in rows:
        out.append(
            f"| {r['algorithm']} | {r['teacher']} | {_pct(r['success_mov0'])} "
            f"(n = {r['episodes_mov0']}) | {_pct(r['success_mov'])} (n = {r['episodes_mov']}) | "
            f"{rate.get((r['algorithm'], r['teacher']), float('nan')):.2f} | {r['learned']} | "
            f"{_fmt(r['median_signals_to_learn_if_learned'], 'signals')} | {r['no_press']} | "
            f"{r['mov0_lock']} | {r['wrong_mov']} | {r['wrong_wrt']} | "
            f"{r['wrong_distance']} |")
    return "\n".join(out)


def paired_table(rows: Sequence[dict[str, Any]]) -> str:
    if not rows:
        return "(no Bayesian learner in this run)"
    out = ["| teacher | Bayesian learner | vs | success: both | only the Bayesian learner | "
           "only the other | p (sign test) | both learned | median signals to learn there: "
           "Bayesian | the other | Bayesian needed fewer | more |",
           "|" + "|".join(["---"] * 12) + "|"]
    for r in rows:
        kind = "signals" if r["both_learned"] else ""
        # an earlier run's JSON (--from-json) may have no p: computed from its counts
        p = r.get("p_value")
        if p is None:
            from .compare import sign_test_p

            p = sign_test_p(r["only_reference"], r["only_other"])
        out.append(
            f"| {r['teacher']} | {r['reference']} | {r['algorithm']} | {r['both']} | "
            f"{r['only_reference']} | {r['only_other']} | {p:.3g} | {r['both_learned']} | "
            f"{_fmt(r['median_signals_to_learn_reference'], kind)} | "
            f"{_fmt(r['median_signals_to_learn_other'], kind)} | "
            f"{r['reference_fewer']} | {r['reference_more']} |")
    return "\n".join(out)


def _tuning_rows(keys: list[str], rows: list[dict[str, Any]]) -> list[str]:
    out = ["| " + " | ".join(keys) + " | success | (Mov, WRT) right | median signals to "
           "learn | median teaching time (s) |",
           "|" + "|".join(["---"] * (len(keys) + 4)) + "|"]
    for row in rows:
        out.append("| " + " | ".join(str(row["params"][k]) for k in keys) + " | "
                   f"{row['successes']}/{row['episodes']} | "
                   f"{row.get('correct', '?')}/{row['episodes']} | "
                   f"{_fmt(row['median_signals_to_learn'], 'signals')} | "
                   f"{_fmt(row['median_teaching_time_s'])} |")
    return out


def _tuning_section(tuning: dict[str, Any] | None) -> str:
    if not tuning:
        return ("## Tuning\n\nNo tuning record was given (`--tuning FILE`, written by "
                "`python -m bayesteach.baselines.tuning`).\n")
    n1, n2 = tuning["episodes"], tuning.get("confirm", 0)
    stages = (f"stage 1: every setting on episodes 0-{n1 - 1}; stage 2: the "
              f"{tuning.get('finalists', 3)} best settings again on episodes {n1}-{n1 + n2 - 1}"
              f", chosen on both stages together ({n1 + n2} episodes)") if n2 else \
        f"every setting on {n1} episodes"
    out = ["## Tuning", "",
           f"Each baseline's key parameters were chosen by a small grid with the "
           f"`{tuning['teacher']}` teacher on episodes of the tuning seed {tuning['seed']} "
           f"(not the evaluation seed: other tasks and layouts); {stages}. Criterion: "
           f"successes, ties broken by the median signals to learn, then the median "
           f"teaching time. The chosen values are the parameter dataclasses' defaults. "
           f"Code at commit {tuning.get('commit') or '?'}"
           f"{' (' + tuning['note'] + ')' if tuning.get('note') else ''}. "
           f"Command: `{tuning.get('command', '')}`.", ""]
    for algo, res in tuning["algorithms"].items():
        grid, fixed, chosen = res["grid"], res["fixed"], res["chosen"]
        keys = list(grid)
        g = ", ".join(f"`{k}` ∈ {grid[k]}" for k in keys)
        f = ", ".join(f"`{k}` = {v}" for k, v in fixed.items()) or "—"
        c = ", ".join(f"`{k}` = {chosen[k]!r}" for k in keys)
        out.append(f"### {algo}\n")
        out.append(f"Grid: {g}; fixed: {f}. **Chosen: {c}**.")
        out.append("")
        out += _tuning_rows(keys, res["results"])
        if res.get("confirmation"):
            out += ["", f"Finalists over both stages ({res['confirmation'][0]['episodes']} "
                    "episodes):", ""]
            out += _tuning_rows(keys, res["confirmation"])
        out.append("")
    return "\n".join(out)


def _git(*args: str) -> str | None:
    try:
        return subprocess.run(["git", *args], capture_output=True, text=True, check=True,
                              timeout=5).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None


def git_commit() -> str | None:
    """``HEAD`` (short), with ``+dirty`` if tracked source files differ from it."""
    head = _git("rev-parse", "--short", "HEAD")
    if not head:
        return None
    dirty = _git("status", "--porcelain", "--untracked-files=no", "--", "src")
    return head + ("+dirty" if dirty else "")


def _teachers_text(cfg: dict[str, Any]) -> str:
    """The setup paragraph's sentence on the teachers."""
    return (f"Teachers: {', '.join(f'`{t}`' for t in cfg['teachers'])}, the simulated ones of "
            f"`bayesteach.teaching.teachers` and `.human_teachers` with their defaults "
            f"(patience 900 s, satisfied after two final presses) except: reaction delay "
            f"median {cfg['delay_median_s']} s (every teacher but `late`, whose delay is its "
            f"own); `noisy` has epsilon = {cfg['noisy_epsilon']} (mistaken presses) and "
            f"mu = {cfg['noisy_mu']} (silence); a `name:key=value` teacher sets those fields "
            f"of its parameters (`sabl:mu=…,epsilon=…`: SABL's trainer grid). Sessions end "
            f"after {cfg.get('max_teaching_s', 900.0):g} s.")


def report_title(arms: Sequence[str]) -> str:
    """What a report compares, for its title: the Bayesian learner and the baselines among
    ``arms`` (named when there is one)."""
    base = [a for a in arms if not a.startswith("bayes")]
    return "the Bayesian learner" + (f" and {len(base)} baselines" if len(base) > 1 else
                                     f" and the {base[0]} baseline" if base else "")


def write_report(result: dict[str, Any], path: Path, *, figure_dir: Path | None = None,
                 tuning: dict[str, Any] | None = None) -> list[Path]:
    """Write ``EVALUATION.md`` (and ``docs/eval_curves.png`` next to it; another report's
    figure is named after the report); the files written."""
    path = Path(path)
    figure_dir = figure_dir if figure_dir is not None else path.parent / "docs"
    figure_dir.mkdir(parents=True, exist_ok=True)
    cfg = result["config"]
    records, rows = result["episodes"], result["rows"]
    arms, teachers = _arms(cfg), cfg["teachers"]
    brk = result.get("breakdown") or breakdown(records, arms, teachers)
    pair = result.get("paired")
    if pair is None:
        pair = paired_all(records, arms, teachers)
    fig = plot_curves(records, arms, teachers)
    meta = result.get("meta", {})
    models = cfg.get("models") or []
    setup = textwrap.fill(
        f"{cfg['episodes']} paired episodes per cell: episode *e* has the same task (Mov ∈ "
        f"0..3, WRT ≠ Mov, separation 150-900 mm, uniform), start layout and teacher random "
        f"stream for every algorithm and teacher, from `SeedSequence({cfg['seed']})`. "
        f"The Bayesian learner `bayes:<model>` with the models "
        f"{', '.join(f'`{m}`' for m in models) or '?'} (each with its default action "
        f"selector, collapsed engine). {_teachers_text(cfg)} Code at commit "
        f"{meta.get('commit') or '?'}; {meta.get('episodes_run', len(records))} episodes in "
        f"{meta.get('wall_s', 0) / 60:.0f} min on {meta.get('workers', '?')} worker(s) "
        f"({meta.get('backend', 'local')}), Python {meta.get('python', '?')}"
        + (f", NumPy {meta['numpy']}, SciPy {meta.get('scipy', '?')} on "
           f"{meta.get('machine', '?')}" if meta.get("numpy") else "")
        + ". Results repeat to the last digit on the same machine and packages; another "
          "NumPy build may round some sums differently and change a cell by an episode or "
          "two.", width=92)
    # one figure per report: EVALUATION.md's is eval_curves.png, another report's is named
    # after it (EVALUATION-people.md: evaluation-people_curves.png)
    png = figure_dir / ("eval_curves.png" if path.stem == "EVALUATION"
                        else f"{path.stem.lower()}_curves.png")
    fig.savefig(png, dpi=100)
    rel = png.relative_to(path.parent) if png.is_relative_to(path.parent) else png
    limit = f"{cfg.get('max_teaching_s', 900.0):g} s"
    text = f"""# Evaluation: {report_title(arms)}

Generated by `bayesteach evaluate` (`src/bayesteach/evaluation.py`; `python -m
bayesteach.evaluation` takes the same options); regenerate with

```
{result.get("command", "")}
```

{setup}

## Results by teacher

{teacher_tables(rows, arms, teachers)}

## All results

{markdown_table(rows)}

**Definitions.** *Success*: the learned task when teaching ends, after the last press and
the silence that follows it (at least one press: a default guess with no press does not
count), is right: (Mov, WRT) right **and** the learned
separation within 50 mm of the true one (a learner that names no separation fails). For
the policy learners (`qlearning`, `tamer`), whose knowledge is a policy: (Mov, WRT) right
and their greedy policy, run for 60 s from the start layout, ends holding Mov (nothing,
for Mov = 0) within 50 mm of the target separation from WRT. *(Mov, WRT) right* (the pair
rate): the pair only, the success rate before issue 10. *Completed*: the robot ends
holding Mov within 50 mm of the target separation, after executing the learned task from
the start layout (`Capture(Mov)` then `Carry(WRT, d)`, or `Approach(WRT, d)` for Mov = 0;
120 s at most) or running the greedy policy (60 s); for the non-policy learners the learned
(Mov, WRT) must be right too. *Signals to learn*: the first press after which the answer is
right (pair and separation within 50 mm; policy learners: the task their rollout performs)
after every later press; *(Mov, WRT)*: the same for the pair only; an episode that never
learns counts as infinitely many, so a median or p90 is ∞ when more than half (a tenth) of
the episodes never learn. *Teaching time*: until the teacher is satisfied or gives up
({limit}). *Confident*: the learner ended saying it is sure (`LearnedTask.confident`; the
baselines and `woodward2009` never do); *confident, wrong*: and its answer is not right.
*Execution error*: |dist(Mov, WRT) − d| of the true task at the end of the execution,
median over the episodes that could be executed (*executable*: a learner with no
separation cannot execute). *Teacher gave up*: the {limit} ran out. *Mistaken presses*:
mean per episode. 95 % CI: Wilson interval of the success rate.

## Where the answers come from

{breakdown_table(brk, rows)}

*Presses per minute*: all presses over all teaching time. *Learned*: episodes with a finite
signals to learn; their median is the signal efficiency of the episodes that did learn. The
last four columns classify the episodes that did not succeed (after at least one press);
*separation*: (Mov, WRT) right but the separation more than 50 mm off or never learned (a
policy learner: its policy did not perform the task).

## Episodes that did not succeed

{failed_episodes(records, arms, teachers)}

To look at one, add `--episode N --sessions DIR` to the command above: it runs episode N of
every cell as this run did and writes the Bayesian arms' sessions to DIR, for `bayesteach
infer` (how each press was read).

## Paired with the Bayesian learner

{paired_table(pair)}

The same episodes (task, layout, teacher stream) for both. *p*: the exact two-sided sign test
on the episodes only one of the two got right (how often a split at least that uneven comes
by chance when neither is better; `bayesteach compare` pairs two runs the same way). *Both
learned*: episodes in which
both reached an answer that stayed right; on those, the median signals to learn of each and
in how many episodes the Bayesian learner needed fewer or more presses.

## Learning curves

![learning curves]({rel})

Solid: fraction of the episodes that have learned for good by *n* presses (signals to learn
≤ n; the median signals to learn is where a curve crosses 0.5). Dotted: fraction whose
answer is right after *n* presses (an episode that ended earlier keeps its last answer).

## What the comparison does and does not give the baselines

- Every baseline knows which primitive it was executing when a press came, and counting and
  append use it; the Bayesian models read only what they observe of the room.
- The baselines' `toward` separations are 150, 200, ..., 900 mm: the evaluated range, 50 mm
  apart, so one of them always lies within the teachers' 30 mm tolerance of the target.
  Random exploration therefore sometimes earns a final press from the final-only teacher,
  which is most of what counting and append learn from it.
- The shaping teacher rewards every re-capture of Mov. Counting's held-ball votes profit
  from it; for Q-learning any discount makes the capture-release loop pay (the tuning chose
  gamma = 0), and TAMER's delay window credits the release before a quick re-capture.
- The policy learners must also *perform* the task with their greedy policy; counting,
  append and the Bayesian learner are judged on their answer (their execution is in the
  *completed* column).

## The learners

- `bayes:<model>`: the Bayesian learner (`teaching.simulate`, collapsed engine, the model's
  default action selector) with a task model of `bayesteach.models.MODELS` (or an import
  path): `woodward2009` is the paper's model and VI.J action selection, `progress` the
  model of presses and silences.
- `counting` ([13]-[15]): counts what the robot was doing at each press (held ball, faced
  ball, ball approached since the last press, the executing primitive's ball) as votes; the
  task is the argmax; explores with random primitives or primitives drawn proportionally to
  how often each was rewarded (`baselines/counting.py`).
- `append` ([9]-[12]): each press appends the executing primitive; the task is read from the
  sequence (last held / captured ball, last `toward` target, separation at the last press);
  explores with random primitives or the current reading (`baselines/append.py`).
- `qlearning` ([16]): tabular Q-learning over a discretised room, the press as reward +1 for
  the executing decision, epsilon-greedy (`baselines/qlearning.py`).
- `tamer` (Knox & Stone): a tabular model H(s, a) of the human reward, credit spread
  uniformly over a 0.2-0.8 s delay window, greedy with a little exploration
  (`baselines/tamer.py`).

All baselines act through the same controller primitives (`face j`, `capture j`,
`release`, `toward j, s` with s = 150, 200, ..., 900 mm; `baselines/primitives.py`) and the
same runner as the Bayesian robot's `TeachingLoop` (re-plan on each press, 3 s after the
plan is done, or on a failed / 30 s timed-out goal).

{_tuning_section(tuning)}
"""
    path.write_text(text, encoding="utf-8")
    return [path, png]


# --------------------------------------------------------------------------------------
# The command
# --------------------------------------------------------------------------------------


def _names(text: str, registry: Any, what: str) -> tuple[str, ...]:
    """Comma-separated names; each registered, an import path, or (algorithms)
    ``bayes:<model>``."""
    from .registry import is_import_path

    names = tuple(n.strip() for n in text.split(",") if n.strip())
    bad = [n for n in names if n not in registry and not is_import_path(n)]
    if bad or not names:
        valid = ", ".join(registry)
        raise ValueError(f"unknown {what} {', '.join(map(repr, bad)) or '(none)'}; "
                         f"valid: {valid}")
    return names


def _floats(text: str, what: str) -> tuple[float, ...]:
    try:
        vals = tuple(float(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise ValueError(f"{what} must be comma-separated numbers, got {text!r}") from None
    if not vals:
        raise ValueError(f"{what} must not be empty")
    return vals


def register(subparsers: Any) -> argparse.ArgumentParser:
    """Add ``evaluate`` to the ``bayesteach`` subcommands (``cli._EXTRA_COMMANDS``)."""
    p = subparsers.add_parser(
        "evaluate", help="every learner under every teacher, paired seeded episodes",
        description="Run the Bayesian learner (one arm per task model) and the baselines "
                    "(counting, append, qlearning, tamer) under the simulated teachers on "
                    "the same seeded tasks and layouts; summary rows as JSON, a Markdown "
                    "report.")
    p.add_argument("--algorithms", default="bayes,counting,append,qlearning,tamer",
                   help="comma-separated (default: all); bayes runs once per --models, "
                        "bayes:MODEL once with MODEL")
    p.add_argument("--models", default=None,
                   help="the Bayesian learner's task models, comma-separated: registered "
                        "(progress, woodward2009) or pkg.mod:Name (default: the default "
                        "model)")
    p.add_argument("--teachers", default="shaping,final-only,noisy",
                   help="comma-separated teacher specs NAME[:key=value,...]: a registered "
                        "teacher (shaping, final-only, noisy, sabl, double-tap, stray, late, "
                        "raising-bar, captures-final, glance) or pkg.mod:Name, optionally setting "
                        "number fields of its parameters, e.g. sabl:mu=0.5,epsilon=0.2 "
                        "(default: shaping,final-only,noisy)")
    p.add_argument("--sabl-grid", action="store_true",
                   help="add the SABL trainer grid: sabl:mu=M,epsilon=E for every M of "
                        "--sabl-mu and E of --sabl-epsilon")
    p.add_argument("--sabl-mu", default=",".join(f"{m:g}" for m in SABL_MU),
                   help="--sabl-grid silences (default: %(default)s)")
    p.add_argument("--sabl-epsilon", default=",".join(f"{e:g}" for e in SABL_EPSILON),
                   help="--sabl-grid mistakes (default: %(default)s)")
    p.add_argument("--episodes", type=int, default=100, help="per cell (default: 100)")
    p.add_argument("--seed", type=int, default=2026, help="root seed (default: 2026)")
    p.add_argument("--workers", type=int, default=1, help="processes (default: 1)")
    p.add_argument("--backend", choices=("local", "ray"), default="local")
    p.add_argument("--address", default=None, help="Ray cluster address (--backend ray)")
    p.add_argument("--json", dest="json_path", metavar="FILE",
                   help="write the rows and every episode as JSON")
    p.add_argument("--report", metavar="FILE", help="write a Markdown report (EVALUATION.md)")
    p.add_argument("--tuning", metavar="FILE",
                   help="tuning record for the report (default: the one the baselines' "
                        "parameters come from, bayesteach/baselines/tuning_record.json)")
    p.add_argument("--from-json", metavar="FILE",
                   help="do not run: rebuild the report from an earlier --json file")
    p.add_argument("--noisy-epsilon", type=float, default=0.1,
                   help="noisy teacher: probability a press is a mistake (default: 0.1)")
    p.add_argument("--noisy-mu", type=float, default=0.0,
                   help="noisy teacher: probability a reward is withheld (default: 0.0)")
    p.add_argument("--delay-median", type=float, default=0.35,
                   help="the teachers' median reaction delay, s (all but late; default: "
                        "0.35)")
    p.add_argument("--max-teaching-s", "--max-teaching", dest="max_teaching", type=float,
                   default=900.0, help="session limit, simulated s (default: 900)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--episode", type=int, default=None, metavar="N",
                   help="run only episode N (0-based) of every cell, as the full run has "
                        "it (to the last digit on the same machine and packages), and print "
                        "one line per cell")
    p.add_argument("--sessions", metavar="DIR", default=None,
                   help="with --episode: write the Bayesian arms' teaching sessions to DIR "
                        "(for bayesteach infer)")
    p.set_defaults(func=cmd_evaluate, command_line=None)
    return p


def config_from_args(args: argparse.Namespace) -> EvalConfig:
    """The :class:`EvalConfig` of ``bayesteach evaluate``'s options (ValueError/KeyError:
    one line)."""
    from .baselines import ALGORITHMS
    from .models import MODELS

    teachers = split_teachers(args.teachers)
    if args.sabl_grid:
        grid = sabl_grid(_floats(args.sabl_mu, "--sabl-mu"),
                         _floats(args.sabl_epsilon, "--sabl-epsilon"))
        teachers += tuple(t for t in grid if t not in teachers)
    models = None if args.models is None else _names(args.models, MODELS, "model")
    algorithms = tuple(a for a in _names(args.algorithms, ALGORITHMS, "algorithm"))
    return EvalConfig(algorithms=algorithms, teachers=teachers, models=models,
                      episodes=args.episodes, seed=args.seed,
                      noisy_epsilon=args.noisy_epsilon, noisy_mu=args.noisy_mu,
                      delay_median_s=args.delay_median, max_teaching_s=args.max_teaching)


def _json_file(path: str, option: str) -> Any:
    """The JSON in ``path``; a file that is not JSON is a ValueError naming the option."""
    text = Path(path).read_bytes()
    try:
        return json.loads(text)
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{option} {path}: not a JSON file ({exc})") from None
    except RecursionError:
        raise ValueError(f"{option} {path}: JSON nested too deeply") from None


def load_results(path: str) -> dict[str, Any]:
    """An earlier ``evaluate --json`` file, analysed again (``--from-json``).

    Raises
    ------
    ValueError
        One line naming ``--from-json``, the file and what is wrong (not JSON, not an
        object with ``config`` and ``episodes``, an episode missing a field...).
    OSError
        The file cannot be read.
    """
    data = _json_file(path, "--from-json")
    where = f"--from-json {path}"
    if not isinstance(data, dict) or not isinstance(data.get("config"), dict) \
            or not isinstance(data.get("episodes"), list):
        raise ValueError(f"{where}: not an 'evaluate --json' file (expected an object with "
                         "'config' and 'episodes')")
    cfg = data["config"]
    arms = cfg.get("arms") or cfg.get("algorithms")
    for key, value in (("arms", arms), ("teachers", cfg.get("teachers"))):
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            raise ValueError(f"{where}: config.{key} must be a list of names")
    for i, rec in enumerate(data["episodes"]):
        if not isinstance(rec, dict):
            raise ValueError(f"{where}: episodes[{i}] is not an object")
    try:
        return analyse(data)
    except (KeyError, TypeError, AttributeError, IndexError, ZeroDivisionError) as exc:
        what = f"missing field {exc.args[0]!r}" if isinstance(exc, KeyError) else str(exc)
        raise ValueError(f"{where}: not a valid 'evaluate --json' file: {what}") from None


def cmd_evaluate(args: argparse.Namespace) -> int:
    from .baselines import TUNING_RECORD

    record = Path(args.tuning) if args.tuning else TUNING_RECORD
    tuning = _json_file(str(record), "--tuning") if record.is_file() else None
    if args.tuning and not record.is_file():
        raise ValueError(f"--tuning {args.tuning}: no such file")
    if not 1 <= args.workers <= MAX_WORKERS:
        raise ValueError(f"--workers must be in 1..{MAX_WORKERS}, got {args.workers}")
    from .outputs import output_target

    if args.sessions is not None and args.episode is None:
        raise ValueError("--sessions needs --episode N (the episode whose sessions to write)")
    if args.episode is not None:
        for flag, given in (("--from-json", args.from_json), ("--report", args.report),
                            ("--json", args.json_path)):
            if given:
                raise ValueError(f"--episode runs one episode per cell; it takes no {flag}")
        if args.episode < 0:
            raise ValueError(f"--episode must be >= 0, got {args.episode}")
        sessions = None
        if args.sessions is not None:
            sessions = Path(args.sessions)
            if sessions.exists() and not sessions.is_dir():
                raise ValueError(f"--sessions {args.sessions}: not a directory")
        records = reproduce_episode(config_from_args(args), args.episode, sessions)
        print("\n".join(episode_lines(records)))
        return 0
    for path in (args.json_path, args.report):   # a directory fails before the run
        if path is not None:
            output_target(path)
    if args.from_json:
        result = load_results(args.from_json)
    else:
        cfg = config_from_args(args)
        command = args.command_line or shlex.join(
            ["bayesteach", "evaluate", *sys.argv[2:]] if sys.argv[1:2] == ["evaluate"]
            else ["bayesteach", "evaluate"])
        result = main_evaluate(cfg, workers=args.workers, backend=args.backend,
                               address=args.address, progress=not args.quiet,
                               command=command)
    if args.json_path:
        Path(args.json_path).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json_path).write_text(json.dumps(result, indent=1) + "\n")
    if args.report:
        write_report(result, Path(args.report), tuning=tuning)
    print(markdown_table(result["rows"]))
    return 0


#: bounds of ``evaluate`` (issue 12): episodes per cell, episodes in all, teaching time
#: per session (10 h of simulated time), worker processes
MAX_EPISODES = 100_000
MAX_JOBS = 1_000_000
MAX_TEACHING_S = 36_000.0
MAX_WORKERS = 256


def main_evaluate(cfg: EvalConfig, *, workers: int = 1, backend: str = "local",
                  address: str | None = None, progress: bool = False,
                  command: str = "", params: dict[str, Any] | None = None) -> dict[str, Any]:
    """Run the grid; ``{"config", "command", "meta", "rows", "episodes"}`` (JSON-ready)."""
    t0 = time.perf_counter()
    commit = git_commit()         # before running: the code the episodes ran with
    jobs = jobs_for(cfg, params)
    records = run_grid(jobs, workers=workers, backend=backend, address=address,
                       progress=progress)
    wall = {a: float(np.mean([r["wall_time_s"] for r in records if r["algorithm"] == a]))
            for a in cfg.arms}
    import scipy

    # the numbers are reproducible on one machine with one set of packages; another NumPy
    # build rounds some sums differently, and a session is chaotic enough for that to change
    # a cell by an episode or two (EVALUATION-robustness.md at 786bd4c and 7b89730)
    meta = {"commit": commit, "python": platform.python_version(),
            "numpy": np.__version__, "scipy": scipy.__version__,
            "machine": platform.machine(),
            "workers": workers, "backend": backend, "episodes_run": len(records),
            "wall_s": time.perf_counter() - t0, "mean_episode_wall_s": wall}
    return analyse({"config": cfg.to_json(), "command": command, "meta": meta,
                    "episodes": records})


def _arms(cfg: dict[str, Any]) -> list[str]:
    return list(cfg.get("arms") or cfg["algorithms"])


def analyse(result: dict[str, Any]) -> dict[str, Any]:
    """Add ``rows``, ``breakdown`` and ``paired`` (every ``bayes`` arm against the others)."""
    cfg, records = result["config"], result["episodes"]
    if records and "pair_correct" not in records[0]:
        raise ValueError("these episodes predate success requiring the separation (no "
                         "'pair_correct'); run the evaluation again")
    arms, teachers = _arms(cfg), cfg["teachers"]
    return {**result, "rows": summarise(records, arms, teachers),
            "breakdown": breakdown(records, arms, teachers),
            "paired": paired_all(records, arms, teachers)}


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m bayesteach.evaluation [options]``: ``bayesteach evaluate`` on its own."""
    argv = list(sys.argv[1:] if argv is None else argv)
    p = argparse.ArgumentParser(prog="bayesteach")
    register(p.add_subparsers(dest="command", required=True))
    args = p.parse_args(["evaluate", *argv])
    args.command_line = shlex.join(["bayesteach", "evaluate", *argv])
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    try:
        return int(args.func(args) or 0)
    except (ValueError, KeyError) as exc:
        msg = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
        print(f"bayesteach evaluate: {msg}", file=sys.stderr)
        return 2
    except OSError as exc:     # a missing --from-json, a directory for --json
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"bayesteach evaluate: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
