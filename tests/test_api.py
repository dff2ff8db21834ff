"""The public API: ``import bayesteach`` and what it offers (issue 9)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import bayesteach

PAPER_SESSION = Path(__file__).resolve().parents[1] / "examples" / "paper_session.jsonl"


class NearBall1Teacher:
    """A teacher written outside the project: press when the robot is within 300 mm of
    ball 1 (at most every 2 s), stop after three presses or 300 s."""

    name = "near-ball-1"

    def __init__(self, task: bayesteach.Task, rng: np.random.Generator) -> None:
        self.task, self.presses, self.gave_up = task, [], False

    @property
    def satisfied(self) -> bool:
        return len(self.presses) >= 3 or self.gave_up

    def observe(self, t: float, snapshot) -> bool:
        if t > 300.0:
            self.gave_up = True
            return False
        near = np.hypot(*(snapshot.robot[:2] - snapshot.balls[0])) < 300.0
        if near and (not self.presses or t - self.presses[-1] >= 2.0):
            self.presses.append(t)
            return True
        return False


def test_public_names() -> None:
    from bayesteach.inference import ENGINES
    from bayesteach.models import MODELS
    from bayesteach.teaching import loop, teachers
    from bayesteach.teaching.actions import SELECTORS

    assert bayesteach.Task is teachers.Task
    assert bayesteach.Teacher is teachers.Teacher
    assert bayesteach.TEACHERS is teachers.TEACHERS
    assert bayesteach.simulate is loop.simulate
    assert bayesteach.MODELS is MODELS
    assert bayesteach.ENGINES is ENGINES
    assert bayesteach.SELECTORS is SELECTORS
    assert callable(bayesteach.infer)
    for name in bayesteach.__all__:
        assert getattr(bayesteach, name) is not None
        assert name in dir(bayesteach)
    with pytest.raises(AttributeError, match="no attribute 'nosuch'"):
        bayesteach.nosuch  # noqa: B018


def _run(code: str) -> str:
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    return out.stdout


def test_import_is_cheap_and_loads_on_first_use() -> None:
    out = _run("import sys, bayesteach\n"
               "print('scipy' in sys.modules, 'bayesteach.teaching' in sys.modules)\n"
               "bayesteach.simulate\n"
               "print('scipy' in sys.modules, 'bayesteach.teaching' in sys.modules)\n")
    assert out.split() == ["False", "False", "True", "True"]


def test_import_registers_gym_env() -> None:
    out = _run("import bayesteach, gymnasium\n"
               "env = gymnasium.make('bayesteach/BallRoom-v0')\n"
               "obs, info = env.reset(seed=1)\n"
               "print(type(env.unwrapped).__name__, env.spec.max_episode_steps)\n")
    assert out.split() == ["BallRoomEnv", "2400"]


def test_env_registration_is_idempotent() -> None:
    gymnasium = pytest.importorskip("gymnasium")
    import warnings

    from gymnasium.envs.registration import registry

    spec = registry["bayesteach/BallRoom-v0"]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no "overriding environment" warning either
        bayesteach._register_env()
        bayesteach._register_env()
    assert registry["bayesteach/BallRoom-v0"] is spec
    env = gymnasium.make("bayesteach/BallRoom-v0")
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)


def test_import_works_without_gymnasium() -> None:
    out = _run("import sys\n"
               "sys.modules['gymnasium'] = None  # as if the `sim` extra were not installed\n"
               "import bayesteach\n"
               "print(bayesteach.Task(mov=1, wrt=2, distance_mm=305.0).wrt)\n")
    assert out.split() == ["2"]


def test_external_teacher_runs_through_simulate() -> None:
    task = bayesteach.Task(mov=1, wrt=2, distance_mm=305.0)
    teacher = NearBall1Teacher(task, np.random.default_rng(0))
    result = bayesteach.simulate(task, teacher, 0, model="woodward2009")
    rewards = list(result.session.signals("reward"))
    assert len(rewards) == len(teacher.presses) == 3
    assert [ev.t for ev in rewards] == pytest.approx(teacher.presses)
    for ev in rewards:  # every press was given within 300 mm of ball 1
        assert np.hypot(*(ev.snapshot.robot[:2] - ev.snapshot.balls[0])) < 300.0
    assert result.teacher == "near-ball-1" and not result.gave_up
    assert result.session.header.meta["teacher"] == "near-ball-1"
    # the written session replays to the in-loop posterior
    assert bayesteach.infer(result.session).learned == result.learned


def test_simulate_takes_model_as_import_path() -> None:
    task = bayesteach.Task(mov=1, wrt=2, distance_mm=305.0)
    by_name = bayesteach.simulate(task, NearBall1Teacher(task, None), 0, model="woodward2009")
    by_path = bayesteach.simulate(task, NearBall1Teacher(task, None), 0,
                                  model="bayesteach.models:Woodward2009")
    assert by_path.learned == by_name.learned
    assert by_path.session.header.meta["model"] == "bayesteach.models:Woodward2009"


@pytest.mark.parametrize("engine", ["collapsed", "enumerate"])
def test_infer_matches_infer_session(engine: str) -> None:
    from bayesteach.models import DEFAULT_MODEL
    from bayesteach.replay import infer_session
    from bayesteach.session import read_session

    session = read_session(PAPER_SESSION)
    expected = infer_session(session, "woodward2009", engine).to_json()
    assert expected["signals"]  # the example has rewards to compare
    for given in (session, PAPER_SESSION, str(PAPER_SESSION)):
        got = bayesteach.infer(given, model="woodward2009", engine=engine).to_json()
        assert got == expected
    # without a model: the one the session was taught with (the example names none: the
    # paper's), not the default model
    assert DEFAULT_MODEL != "woodward2009"
    assert bayesteach.infer(session, engine=engine).to_json() == expected


def test_infer_passes_engine_options() -> None:
    from bayesteach.replay import infer_session
    from bayesteach.session import read_session

    session = read_session(PAPER_SESSION)
    opts = {"n_particles": 200, "seed": 4}
    expected = infer_session(session, "woodward2009", "particles", engine_options=opts)
    got = bayesteach.infer(PAPER_SESSION, engine="particles", engine_options=opts)
    assert got.to_json() == expected.to_json()


def test_infer_unknown_model_lists_valid() -> None:
    with pytest.raises(KeyError, match="unknown model 'nosuch'; valid: .*woodward2009"):
        bayesteach.infer(PAPER_SESSION, model="nosuch")
