"""Tests of the blind-written teachers of :mod:`bayesteach.teaching.blind3`.

They are driven by a scripted robot written here (no project simulator): it turns to Mov,
drives into it (the held ball then sits ``RING_MM`` ahead of the robot's centre), turns to
WRT and moves until the separation is right, then stays; for Mov = 0 it places itself.
Useless robots spin in place or stand far away.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import bayesteach.teaching
from bayesteach.geometry import separation, wrap_angle
from bayesteach.snapshot import Snapshot
from bayesteach.task import Task
from bayesteach.teaching import blind3
from bayesteach.teaching.blind3 import (
    BLIND3_TEACHERS,
    FirstTimeUser,
    ImprovementCoach,
    TiringTeacher,
)

DT_S = 0.05
SESSION_S = 600.0
RING_MM = 150.0
SPEED_MM_S = 300.0
TURN_RAD_S = 2.0

BALLS = ((1800.0, 1200.0), (2400.0, 500.0), (900.0, 1500.0))
START = (500.0, 400.0, 0.0)
FAR_CORNER = (3900.0, 2900.0, 0.0)

TASKS = [
    Task(mov=1, wrt=2, distance_mm=400.0),
    Task(mov=3, wrt=1, distance_mm=700.0),
    Task(mov=0, wrt=2, distance_mm=300.0),
    Task(mov=2, wrt=3, distance_mm=900.0),
    Task(mov=0, wrt=3, distance_mm=150.0),
]
NAMES = sorted(BLIND3_TEACHERS)


class ScriptedRobot:
    """A tiny kinematic robot.

    ``mode`` is ``"helpful"`` (does the task), ``"spin"`` (turns in place), ``"stand"``
    (stays put) or ``"tease"`` (faces Mov and drives 2.5 s towards it, 2.5 s back, again).
    """

    def __init__(self, task: Task, mode: str, start=START) -> None:
        self.task = task
        self.mode = mode
        self.pose = np.array(start, dtype=np.float64)
        self.balls = np.array(BALLS, dtype=np.float64)
        self.held = 0
        self.clock = 0.0
        if mode == "tease":
            ball = self.balls[task.mov - 1]
            self.pose[2] = math.atan2(ball[1] - self.pose[1], ball[0] - self.pose[0])

    def snapshot(self) -> Snapshot:
        return Snapshot(robot=self.pose.copy(), balls=self.balls.copy(), held=self.held)

    def _turn_to(self, point: np.ndarray, dt: float) -> bool:
        """Turn towards ``point``; True once facing it."""
        x, y, heading = self.pose
        bearing = wrap_angle(math.atan2(point[1] - y, point[0] - x) - heading)
        if abs(bearing) < 0.02:
            return True
        step = max(-TURN_RAD_S * dt, min(TURN_RAD_S * dt, bearing))
        self.pose[2] = wrap_angle(heading + step)
        return False

    def _forward(self, mm: float) -> None:
        self.pose[0] += mm * math.cos(self.pose[2])
        self.pose[1] += mm * math.sin(self.pose[2])

    def step(self, dt: float) -> None:
        task = self.task
        self.clock += dt
        if self.mode == "spin":
            self.pose[2] = wrap_angle(self.pose[2] + 1.2 * dt)
        elif self.mode == "tease":
            self._forward(SPEED_MM_S * dt * (1.0 if self.clock % 5.0 < 2.5 else -1.0))
        elif self.mode == "helpful":
            if task.mov != 0 and self.held != task.mov:
                ball = self.balls[task.mov - 1]
                if self._turn_to(ball, dt):
                    gap = math.hypot(*(ball - self.pose[:2])) - RING_MM
                    if gap <= 1.0:
                        self.held = task.mov
                    else:
                        self._forward(min(SPEED_MM_S * dt, gap))
            elif self._turn_to(self.balls[task.wrt - 1], dt):
                error = separation(self.snapshot(), task.mov, task.wrt) - task.distance_mm
                if abs(error) > 2.0:  # facing WRT, forward shrinks the separation
                    self._forward(max(-SPEED_MM_S * dt, min(SPEED_MM_S * dt, error)))
        if self.held:
            heading = self.pose[2]
            self.balls[self.held - 1] = self.pose[:2] + RING_MM * np.array(
                [math.cos(heading), math.sin(heading)]
            )


def run_session(teacher, robot: ScriptedRobot, session_s: float = SESSION_S):
    """Step robot and teacher until the teacher is satisfied or the session ends."""
    n_steps = round(session_s / DT_S)
    landed = []
    for i in range(n_steps + 1):
        t = i * DT_S
        if teacher.observe(t, robot.snapshot()):
            landed.append(t)
        if teacher.satisfied:
            break
        robot.step(DT_S)
    return landed


def make(name: str, task: Task, seed: int, params=None):
    return BLIND3_TEACHERS[name](task, np.random.default_rng(seed), params)


def test_registry_holds_three_distinct_persons():
    assert set(BLIND3_TEACHERS.values()) == {ImprovementCoach, TiringTeacher, FirstTimeUser}
    for name, cls in BLIND3_TEACHERS.items():
        assert cls.name == name


def test_every_parameter_is_documented_with_its_finding():
    doc = blind3.__doc__
    for cls in BLIND3_TEACHERS.values():
        for key, knob in cls.KNOBS.items():
            assert f"``{key}``" in doc and f"``{knob.finding}``" in doc
            low, high = knob.allowed
            assert low <= knob.typical[0] <= knob.typical[1] <= high


@pytest.mark.parametrize("name", NAMES)
def test_satisfies_the_teacher_protocol(name):
    teacher = make(name, TASKS[0], seed=1)
    assert isinstance(teacher, bayesteach.teaching.Teacher)
    assert teacher.task == TASKS[0]
    assert not teacher.satisfied and not teacher.gave_up
    assert teacher.presses == [] and teacher.log == []


@pytest.mark.parametrize("name", NAMES)
def test_same_seed_gives_identical_presses(name):
    runs = []
    for _ in range(2):
        teacher = make(name, TASKS[1], seed=7)
        run_session(teacher, ScriptedRobot(TASKS[1], "helpful"))
        runs.append((teacher.presses, teacher.log, dict(teacher.params)))
    assert runs[0] == runs[1]
    assert runs[0][0]


@pytest.mark.parametrize("name", NAMES)
def test_seed_picks_the_individual(name):
    a, b = make(name, TASKS[0], seed=1), make(name, TASKS[0], seed=2)
    assert dict(a.params) != dict(b.params)
    for key, knob in type(a).KNOBS.items():
        assert knob.typical[0] <= a.params[key] <= knob.typical[1]


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("task", TASKS, ids=lambda k: f"mov{k.mov}-wrt{k.wrt}-{k.distance_mm:g}")
def test_helpful_robot_is_rewarded_and_satisfies(name, task):
    for seed in (3, 4):
        teacher = make(name, task, seed)
        landed = run_session(teacher, ScriptedRobot(task, "helpful"))
        assert teacher.satisfied and not teacher.gave_up, (seed, teacher.log)
        assert len(teacher.presses) >= 1
        assert teacher.presses == landed
        assert teacher.presses[-1] < 120.0


@pytest.mark.parametrize("name", NAMES)
def test_helpful_robot_is_shaped_along_the_way(name):
    """Across individuals, presses also come before the goal: pick-up and progress."""
    task = TASKS[3]
    early = 0
    for seed in range(6):
        teacher = make(name, task, seed)
        run_session(teacher, ScriptedRobot(task, "helpful"))
        early += sum("right distance" not in r and "held it" not in r for _, r in teacher.log)
    assert early >= 6


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("mode", ["spin", "stand"])
def test_useless_robot_gets_few_presses_and_no_satisfaction(name, mode):
    task = TASKS[0]
    start = FAR_CORNER if mode == "stand" else START
    helpful = make(name, task, seed=5)
    run_session(helpful, ScriptedRobot(task, "helpful"))
    helpful_rate = len(helpful.presses) / helpful.presses[-1]
    for seed in (5, 6):
        teacher = make(name, task, seed)
        run_session(teacher, ScriptedRobot(task, mode, start))
        assert teacher.gave_up and teacher.satisfied, teacher.log
        assert len(teacher.presses) <= 8, teacher.log
        if teacher.presses:
            assert len(teacher.presses) / SESSION_S < helpful_rate / 5
        assert all("goal" not in r and "right distance" not in r for _, r in teacher.log)


@pytest.mark.parametrize("name", NAMES)
def test_gave_up_teacher_is_satisfied_and_presses_no_more(name):
    task = TASKS[2]
    teacher = make(name, task, seed=11, params={"patience_s": 20.0})
    run_session(teacher, ScriptedRobot(task, "stand", FAR_CORNER))
    assert teacher.gave_up and teacher.satisfied
    n = len(teacher.presses)
    robot = ScriptedRobot(task, "helpful")
    assert not any(teacher.observe(SESSION_S + i * DT_S, robot.snapshot()) for i in range(100))
    assert len(teacher.presses) == n


@pytest.mark.parametrize("name", NAMES)
def test_presses_are_logged_with_reasons(name):
    teacher = make(name, TASKS[0], seed=8)
    run_session(teacher, ScriptedRobot(TASKS[0], "helpful"))
    assert [t for t, _ in teacher.log] == teacher.presses
    assert all(isinstance(r, str) and r for _, r in teacher.log)
    assert teacher.presses == sorted(teacher.presses)


def test_presses_land_after_a_human_delay():
    """With no silence and no pairs, the first-timer's first rewards land late (DELAY)."""
    task = TASKS[0]
    params = {"silence_first": 0.0, "silence_final": 0.0, "pair_first": 0.0,
              "try_button": 0.0, "mistake": 0.0, "delay_first": 2.0, "delay_final": 2.0}
    teacher = FirstTimeUser(task, np.random.default_rng(0), params)
    robot = ScriptedRobot(task, "helpful")
    grabbed_at = None
    for i in range(round(60.0 / DT_S)):
        if robot.held and grabbed_at is None:
            grabbed_at = i * DT_S
        teacher.observe(i * DT_S, robot.snapshot())
        robot.step(DT_S)
    grab_presses = [t for t, r in teacher.log if "grabbed" in r]
    assert grabbed_at is not None and grab_presses
    assert grab_presses[0] - grabbed_at >= 0.15 * 2.0


@pytest.mark.parametrize("name", NAMES)
def test_unknown_parameter_is_named(name):
    with pytest.raises(ValueError, match="'no_such_knob'"):
        make(name, TASKS[0], seed=0, params={"no_such_knob": 1.0})


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("value", [-5.0, 1e9, float("nan"), "high", True])
def test_bad_parameter_value_is_named(name, value):
    with pytest.raises(ValueError, match="'patience_s'"):
        make(name, TASKS[0], seed=0, params={"patience_s": value})


def test_inconsistent_first_timer_parameters_are_named():
    with pytest.raises(ValueError, match="'delay_final'"):
        FirstTimeUser(TASKS[0], np.random.default_rng(0),
                      {"delay_first": 0.5, "delay_final": 1.0})


@pytest.mark.parametrize("name", NAMES)
def test_override_is_applied_and_other_values_unchanged(name):
    base = make(name, TASKS[0], seed=9)
    tuned = make(name, TASKS[0], seed=9, params={"patience_s": 30.0})
    assert tuned.params["patience_s"] == 30.0
    assert {k: v for k, v in tuned.params.items() if k != "patience_s"} == {
        k: v for k, v in base.params.items() if k != "patience_s"
    }


@pytest.mark.parametrize("name", NAMES)
def test_bad_arguments_are_rejected(name):
    cls = BLIND3_TEACHERS[name]
    with pytest.raises(TypeError, match="task"):
        cls("mov=1", np.random.default_rng(0))
    with pytest.raises(TypeError, match="rng"):
        cls(TASKS[0], 0)
    with pytest.raises(TypeError, match="params"):
        cls(TASKS[0], np.random.default_rng(0), [("patience_s", 3.0)])
    teacher = cls(Task(mov=3, wrt=4, distance_mm=300.0), np.random.default_rng(0))
    with pytest.raises(ValueError, match="does not fit"):
        teacher.observe(0.0, ScriptedRobot(TASKS[0], "stand").snapshot())
    teacher = cls(TASKS[0], np.random.default_rng(0))
    teacher.observe(1.0, ScriptedRobot(TASKS[0], "stand").snapshot())
    with pytest.raises(ValueError, match="backwards"):
        teacher.observe(0.5, ScriptedRobot(TASKS[0], "stand").snapshot())


def test_tiring_teacher_withholds_more_when_tired():
    """The same individuals, fully tired from the start, stay silent more often (SILENT)."""
    task = TASKS[3]
    withheld = {}
    for label, fatigue_s in (("fresh", 1e4), ("tired", 1.0)):
        n_withheld = n_deserved = 0
        for seed in range(12):
            teacher = make("tiring_teacher", task, seed,
                           params={"fatigue_s": fatigue_s, "quit_s": 1e4, "patience_s": 1e4})
            run_session(teacher, ScriptedRobot(task, "helpful"))
            assert teacher.satisfied and not teacher.gave_up
            n_withheld += len(teacher.withheld)
            n_deserved += len(teacher.withheld) + sum(
                "slip" not in r and "double tap" not in r for _, r in teacher.log)
        withheld[label] = n_withheld / n_deserved
    assert withheld["fresh"] < 0.35 < withheld["tired"]


def test_coach_rewards_a_best_once_and_the_tiring_teacher_forgets():
    """A robot driving halfway to Mov and back, again and again: the coach's "new best"
    presses come on the first approach only (BAR); the tiring teacher, who compares with
    recent memory, rewards later approaches too, though less once the basics are shown."""
    task = TASKS[0]
    coach_late = tired_late = 0
    for seed in range(6):
        coach = make("improvement_coach", task, seed)
        run_session(coach, ScriptedRobot(task, "tease"), session_s=60.0)
        decided = coach.log + coach.withheld  # pressed or left silent, it was judged a best
        assert any("new best" in r for t, r in decided if t < 5.0)
        coach_late += sum("new best" in r for t, r in decided if t >= 6.0)
        tired = make("tiring_teacher", task, seed)
        run_session(tired, ScriptedRobot(task, "tease"), session_s=60.0)
        tired_late += sum("getting closer" in r for t, r in tired.log + tired.withheld
                          if t >= 6.0)
    assert coach_late <= 1
    assert tired_late >= 6


def test_personas_show_their_habits():
    """Across individuals on a helpful robot: silences, and each persona's signature."""
    reasons = {name: [] for name in NAMES}
    withheld = {name: 0 for name in NAMES}
    for name in NAMES:
        for task in TASKS[:4]:
            for seed in range(5):
                teacher = make(name, task, seed)
                run_session(teacher, ScriptedRobot(task, "helpful"))
                reasons[name] += [r for _, r in teacher.log]
                withheld[name] += len(teacher.withheld)
    assert all(withheld.values())
    assert any("double tap" in r for r in reasons["improvement_coach"])
    assert any("near miss" in r for r in reasons["improvement_coach"])
    assert any("held it" in r for r in reasons["improvement_coach"])
    assert any("unsure it registered" in r for r in reasons["first_time_user"])
    assert any("trying out the button" in r for r in reasons["first_time_user"])
    assert any("picked up" in r for r in reasons["tiring_teacher"])
    assert any("the right way" in r for r in reasons["tiring_teacher"])


def test_first_timer_learns_the_button():
    """Practised (many presses landed), the first-timer's inexperience factor vanishes."""
    teacher = FirstTimeUser(TASKS[0], np.random.default_rng(0))
    fresh = teacher._inexperience()
    teacher._presses.extend([0.0] * 40)
    assert fresh == 1.0 and teacher._inexperience() < 0.01
