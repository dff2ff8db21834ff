"""The blind teachers (``teaching/blind.py``): written without the learner, checked here only
for what any teacher must do: follow the ``Teacher`` protocol, repeat under a seed, reward a
robot that does the task until satisfied, give up on one that never does."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bayesteach.geometry import separation
from bayesteach.snapshot import Snapshot
from bayesteach.task import Task
from bayesteach.teaching import Teacher
from bayesteach.teaching.blind import BLIND_TEACHERS

RING = 200.0           # a held ball's centre ahead of the robot's (mm)
DT = 0.05


def good_robot(task: Task, rest_s: float = 60.0):
    """Snapshots every 0.05 s: turn to Mov, drive to it, take it, carry it toward WRT until
    the separation is right, then stay there (ball 1 to ``task.distance_mm`` from ball 2)."""
    robot = np.array([500.0, 500.0, 0.0])
    balls = np.array([[1500.0, 1500.0], [2500.0, 800.0], [800.0, 2300.0]])
    held = 0

    def snap():
        if held:
            balls[held - 1] = robot[:2] + RING * np.array([math.cos(robot[2]),
                                                           math.sin(robot[2])])
        return Snapshot(robot.copy(), balls.copy(), held)

    def turn_to(p):
        want = math.atan2(p[1] - robot[1], p[0] - robot[0])
        while abs(math.remainder(want - robot[2], math.tau)) > 0.02:
            err = math.remainder(want - robot[2], math.tau)
            robot[2] += math.copysign(min(1.2 * DT, abs(err)), err)
            yield snap()

    yield from turn_to(balls[task.mov - 1])
    while np.hypot(*(balls[task.mov - 1] - robot[:2])) > RING:
        robot[:2] += 220.0 * DT * np.array([math.cos(robot[2]), math.sin(robot[2])])
        yield snap()
    held = task.mov
    yield snap()
    # back the ball toward WRT along the line, facing WRT, until the separation is right
    yield from turn_to(balls[task.wrt - 1])
    while abs(separation(snap(), task.mov, task.wrt) - task.distance_mm) > 5.0:
        sign = 1.0 if separation(snap(), task.mov, task.wrt) > task.distance_mm else -1.0
        robot[:2] += sign * 120.0 * DT * np.array([math.cos(robot[2]), math.sin(robot[2])])
        yield snap()
    for _ in range(int(rest_s / DT)):
        yield snap()


def run(teacher, frames, t_max: float = 900.0) -> float:
    t = 0.0
    for s in frames:
        if teacher.satisfied or t > t_max:
            break
        teacher.observe(t, s)
        t = round(t + DT, 10)
    return t


@pytest.mark.parametrize("cls", BLIND_TEACHERS, ids=lambda c: c.name)
def test_a_robot_that_does_the_task_is_rewarded_until_the_teacher_is_satisfied(cls):
    task = Task(1, 2, 600.0)
    done = 0
    for seed in range(5):
        teacher = cls(task, np.random.default_rng(seed))
        assert isinstance(teacher, Teacher)
        run(teacher, good_robot(task))
        done += teacher.satisfied and not teacher.gave_up
        assert teacher.presses == [t for t, _ in teacher.log]
    assert done >= 4          # the person's own eye may misjudge a session or two


@pytest.mark.parametrize("cls", BLIND_TEACHERS, ids=lambda c: c.name)
def test_the_same_seed_gives_the_same_presses(cls):
    task = Task(1, 2, 600.0)
    a, b = (cls(task, np.random.default_rng(7)) for _ in range(2))
    run(a, good_robot(task))
    run(b, good_robot(task))
    assert a.log == b.log and a.log


@pytest.mark.parametrize("cls", BLIND_TEACHERS, ids=lambda c: c.name)
def test_a_robot_that_never_tries_is_given_up_on(cls):
    task = Task(1, 2, 600.0)
    still = Snapshot(np.array([500.0, 500.0, 0.0]),
                     np.array([[1500.0, 1500.0], [2500.0, 800.0], [800.0, 2300.0]]), 0)
    teacher = cls(task, np.random.default_rng(3))
    run(teacher, iter([still] * int(900 / DT)))
    assert teacher.satisfied and teacher.gave_up
