"""Shared helpers for the world tests: the physical invariants every state must satisfy."""

from __future__ import annotations

import numpy as np
import pytest

from bayesteach.world.physics import WorldParams, WorldState, ring_point

OVERLAP_TOL = 1e-6  # mm


def assert_valid(state: WorldState, params: WorldParams) -> None:
    """Robot and balls inside the room, no overlaps, held ball in the ring."""
    R, r = params.robot_radius, params.ball_radius
    W, H = params.room_width, params.room_height
    x, y, h = state.robot
    tol = OVERLAP_TOL
    assert R - tol <= x <= W - R + tol and R - tol <= y <= H - R + tol, state.robot
    assert -np.pi < h <= np.pi
    b = state.balls
    assert (b >= r - tol).all() and (b[:, 0] <= W - r + tol).all(), b
    assert (b[:, 1] <= H - r + tol).all(), b
    free = np.arange(1, b.shape[0] + 1) != state.held
    d = np.hypot(*(b - state.robot[:2]).T)
    assert (d[free] >= R + r - tol).all(), (d, state.held)
    pair = np.hypot(*(b[:, None, :] - b[None, :, :]).transpose(2, 0, 1))
    iu = np.triu_indices(b.shape[0], 1)
    assert (pair[iu] >= 2 * r - tol).all(), pair
    if state.held:
        np.testing.assert_allclose(b[state.held - 1], ring_point(state.robot, params), atol=1e-9)
    assert abs(state.speed) <= params.max_speed + 1e-12
    assert abs(state.turn_rate) <= params.max_turn_rate + 1e-12


@pytest.fixture
def valid():
    return assert_valid
