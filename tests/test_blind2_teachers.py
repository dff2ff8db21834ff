"""What any simulated teacher in :mod:`bayesteach.teaching.blind2` must do.

A small scripted robot is written here (independent of the simulator): it turns to Mov,
drives to it, picks it up (the ball then sits 150 mm ahead of the robot's centre), carries it
toward WRT until the separation is right and stays; for Mov = 0 it drives itself to the
right distance. Useless robots spin in place or stand still far away.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from bayesteach.snapshot import Snapshot
from bayesteach.task import Task
from bayesteach.teaching import Teacher
from bayesteach.teaching.blind2 import BLIND2_TEACHERS

DT = 0.05
RING_MM = 150.0
BALLS = np.array([[600.0, 2400.0], [2300.0, 2200.0], [1500.0, 600.0]])
START = (1500.0, 1600.0, 0.3)
TASKS = [
    Task(mov=1, wrt=2, distance_mm=400.0),
    Task(mov=3, wrt=1, distance_mm=250.0),
    Task(mov=2, wrt=3, distance_mm=800.0),
    Task(mov=0, wrt=2, distance_mm=500.0),
]


def _wrap(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))


class DoerRobot:
    """Does the task: turn to Mov, drive, pick up, carry toward WRT, stop at the distance."""

    SPEED = 250.0
    TURN = 1.8

    def __init__(self, task: Task) -> None:
        self.task = task
        self.pose = np.array(START)
        self.balls = BALLS.copy()
        self.held = 0
        self.phase = "fetch" if task.mov > 0 else "place"

    def _ring(self) -> np.ndarray:
        h = self.pose[2]
        return self.pose[:2] + RING_MM * np.array([math.cos(h), math.sin(h)])

    def _turn_to(self, target: np.ndarray) -> float:
        d = target - self.pose[:2]
        err = _wrap(math.atan2(d[1], d[0]) - self.pose[2])
        self.pose[2] = _wrap(self.pose[2] + float(np.clip(err, -self.TURN * DT, self.TURN * DT)))
        return abs(err)

    def _drive(self, step: float) -> None:
        h = self.pose[2]
        self.pose[:2] += step * np.array([math.cos(h), math.sin(h)])

    def step(self) -> Snapshot:
        task = self.task
        if self.phase == "fetch":
            target = self.balls[task.mov - 1]
            if self._turn_to(target) < 0.05:
                dist = float(np.hypot(*(target - self.pose[:2])))
                self._drive(min(self.SPEED * DT, max(dist - RING_MM, 0.0)))
                if dist - RING_MM <= 1.0:
                    self.held = task.mov
                    self.phase = "place"
        elif self.phase == "place":
            wrt = self.balls[task.wrt - 1]
            if self._turn_to(wrt) < 0.05:
                point = self._ring() if task.mov > 0 else self.pose[:2]
                gap = float(np.hypot(*(point - wrt))) - task.distance_mm
                if abs(gap) <= 3.0:
                    self.phase = "stay"
                else:
                    self._drive(float(np.clip(gap, -self.SPEED * DT, self.SPEED * DT)))
        if self.held:
            self.balls[self.held - 1] = self._ring()
        return Snapshot(self.pose.copy(), self.balls.copy(), self.held)


class SpinRobot:
    """Spins in place, never approaching anything."""

    def __init__(self, task: Task) -> None:
        self.pose = np.array(START)

    def step(self) -> Snapshot:
        self.pose[2] = _wrap(self.pose[2] + 1.2 * DT)
        return Snapshot(self.pose.copy(), BALLS.copy(), 0)


class IdleRobot:
    """Stands still far from every ball."""

    def __init__(self, task: Task) -> None:
        self.snap = Snapshot(np.array([2900.0, 100.0, 2.0]), BALLS.copy(), 0)

    def step(self) -> Snapshot:
        return self.snap


def run(cls, task: Task, robot_cls, seed: int, t_max: float):
    teacher = cls(task, np.random.default_rng(seed))
    robot = robot_cls(task)
    landed: list[float] = []
    n = int(round(t_max / DT))
    for i in range(n):
        t = i * DT
        if teacher.observe(t, robot.step()):
            landed.append(t)
        if teacher.satisfied:
            # a satisfied teacher presses no more
            for j in range(1, 40):
                assert not teacher.observe(t + j * DT, robot.step())
            break
    return teacher, landed


@pytest.mark.parametrize("cls", BLIND2_TEACHERS, ids=lambda c: c.__name__)
def test_interface(cls):
    task = TASKS[0]
    teacher = cls(task, np.random.default_rng(0))
    assert isinstance(teacher, Teacher)
    assert isinstance(teacher.name, str) and teacher.name
    assert teacher.task == task
    assert not teacher.satisfied and not teacher.gave_up
    assert teacher.presses == [] and teacher.log == []
    snap = DoerRobot(task).step()
    assert isinstance(teacher.observe(0.0, snap), bool)
    assert len({c.name for c in BLIND2_TEACHERS}) == len(BLIND2_TEACHERS)


@pytest.mark.parametrize("cls", BLIND2_TEACHERS, ids=lambda c: c.__name__)
def test_repeatable_under_seed(cls):
    a, la = run(cls, TASKS[0], DoerRobot, seed=7, t_max=120.0)
    b, lb = run(cls, TASKS[0], DoerRobot, seed=7, t_max=120.0)
    assert la == lb
    assert a.presses == b.presses and a.log == b.log
    assert a.satisfied == b.satisfied and a.gave_up == b.gave_up


@pytest.mark.parametrize("cls", BLIND2_TEACHERS, ids=lambda c: c.__name__)
@pytest.mark.parametrize("task", TASKS, ids=lambda k: f"mov{k.mov}-wrt{k.wrt}-{k.distance_mm:g}")
def test_doer_gets_presses_and_satisfies(cls, task):
    for seed in range(4):
        teacher, landed = run(cls, task, DoerRobot, seed=100 + seed, t_max=180.0)
        assert teacher.satisfied, (seed, teacher.log)
        assert not teacher.gave_up
        assert landed, seed
        assert teacher.presses == landed
        assert [t for t, _ in teacher.log] == landed
        assert all(isinstance(r, str) and r for _, r in teacher.log)


@pytest.mark.parametrize("cls", BLIND2_TEACHERS, ids=lambda c: c.__name__)
@pytest.mark.parametrize("robot_cls", [SpinRobot, IdleRobot], ids=lambda c: c.__name__)
def test_useless_robot_never_satisfies(cls, robot_cls):
    task = TASKS[0]
    for seed in range(2):
        patience = cls(task, np.random.default_rng(0)).patience_s
        teacher, _ = run(cls, task, robot_cls, seed=200 + seed, t_max=patience + 60.0)
        # satisfied only by giving up, and giving up within the patience it has
        assert teacher.gave_up, seed
        assert teacher.satisfied
        presses = teacher.presses
        assert presses == sorted(presses)
