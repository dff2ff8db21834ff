"""``BallRoomEnv``: a thin Gymnasium environment over :mod:`bayesteach.world.physics`.

The env owns no physics: ``reset`` calls :func:`~bayesteach.world.physics.initial`,
``step`` calls :func:`~bayesteach.world.physics.transition` then
:func:`~bayesteach.world.physics.observe`. The reward is always 0.0: the teacher's signal
comes from outside the environment. Registered as ``bayesteach/BallRoom-v0`` on import of
:mod:`bayesteach.world`.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from bayesteach.snapshot import Snapshot
from bayesteach.world.physics import (
    Action,
    WorldParams,
    WorldState,
    initial,
    observe,
    transition,
)

__all__ = ["BALL_COLOURS", "BallRoomEnv"]

#: RGB colour of ball j is ``BALL_COLOURS[(j - 1) % len(BALL_COLOURS)]``.
BALL_COLOURS = (
    (214, 39, 40),  # 1 red
    (44, 160, 44),  # 2 green
    (31, 119, 180),  # 3 blue
    (255, 127, 14),  # 4 orange
    (148, 103, 189),  # 5 purple
    (140, 86, 75),  # 6 brown
    (227, 119, 194),  # 7 pink
    (188, 189, 34),  # 8 olive
    (23, 190, 207),  # 9 cyan
)
_FLOOR = (236, 234, 224)
_WALL = (90, 90, 90)
_ROBOT = (55, 60, 72)
_RING = (150, 205, 235)
_HEADING = (255, 255, 255)

# 3 x 5 bitmap digits, rows top to bottom
_DIGITS = {
    "0": "111101101101111", "1": "010110010010111", "2": "111001111100111",
    "3": "111001111001111", "4": "101101111001001", "5": "111100111001111",
    "6": "111100111101111", "7": "111001001001001", "8": "111101111101111",
    "9": "111101111001111",
}  # fmt: skip
_RESET_OPTIONS = ("robot", "balls", "held")


class BallRoomEnv(gym.Env):
    """The paper's platform (VI.A): a disc robot with a capture ring and B balls in a room.

    Parameters
    ----------
    params : WorldParams, optional
        Physics; default ``WorldParams()`` (3 m x 3 m room, 3 balls).
    render_mode : {"rgb_array"} or None
    render_size : int
        Length in pixels of the rendered image's longer side.

    Notes
    -----
    Observation (a ``spaces.Dict``): ``robot`` (3,) float64 ``[x, y, heading]``, ``balls``
    (B, 2) float64, ``held`` in 0..B; with camera noise it is the noisy camera reading.
    Action (a ``spaces.Dict``): ``drive`` (2,) float64 ``[speed mm/s, turn rad/s]`` in
    physical units (hence Gymnasium's "normalised Box" warning), ``release`` in {0, 1}.
    A :class:`~bayesteach.world.physics.Action` is accepted too. ``info`` holds the
    observed ``Snapshot`` under ``"snapshot"`` and the simulated time under ``"t"``.
    ``reset(options=...)`` accepts ``robot``, ``balls`` and ``held`` as for
    :func:`~bayesteach.world.physics.initial`. Episodes never terminate; the registered
    env truncates after ``max_episode_steps``.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(
        self,
        params: WorldParams | None = None,
        render_mode: str | None = None,
        render_size: int = 400,
    ) -> None:
        if params is None:
            params = WorldParams()
        if not isinstance(params, WorldParams):
            raise TypeError(f"params must be a WorldParams, got {type(params).__name__}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be one of {self.metadata['render_modes']} or None, "
                f"got {render_mode!r}"
            )
        if int(render_size) != render_size or render_size < 32:
            raise ValueError(f"render_size must be an integer >= 32, got {render_size!r}")
        self.params = params
        self.render_mode = render_mode
        B, W, H = params.n_balls, params.room_width, params.room_height
        self.observation_space = spaces.Dict(
            {
                "robot": spaces.Box(
                    low=np.array([0.0, 0.0, -np.pi]),
                    high=np.array([W, H, np.pi]),
                    dtype=np.float64,
                ),
                "balls": spaces.Box(
                    low=np.zeros((B, 2)),
                    high=np.tile([W, H], (B, 1)).astype(np.float64),
                    dtype=np.float64,
                ),
                "held": spaces.Discrete(B + 1),
            }
        )
        self.action_space = spaces.Dict(
            {
                "drive": spaces.Box(
                    low=np.array([-params.max_speed, -params.max_turn_rate]),
                    high=np.array([params.max_speed, params.max_turn_rate]),
                    dtype=np.float64,
                ),
                "release": spaces.Discrete(2),
            }
        )
        self._state: WorldState | None = None
        # render raster: world coordinates of pixel centres (y up in the world, down in rows)
        scale = int(render_size) / max(W, H)
        self._scale = scale
        self._px_x = (np.arange(max(1, round(W * scale))) + 0.5) / scale
        self._px_y = H - (np.arange(max(1, round(H * scale))) + 0.5) / scale

    @property
    def state(self) -> WorldState:
        """The true (noise-free) world state."""
        if self._state is None:
            raise RuntimeError("call reset() first")
        return self._state

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = sorted(set(options) - set(_RESET_OPTIONS))
        if unknown:
            raise ValueError(f"unknown reset options {unknown}; valid: {list(_RESET_OPTIONS)}")
        self._state = initial(self.params, self.np_random, **options)
        return self._observe()

    def step(self, action) -> tuple[dict[str, Any], float, bool, bool, dict[str, Any]]:
        if self._state is None:
            raise RuntimeError("call reset() before step()")
        if not isinstance(action, Action):
            speed, turn = np.asarray(action["drive"], dtype=np.float64).reshape(2)
            action = Action(float(speed), float(turn), bool(action["release"]))
        self._state = transition(self._state, action, self.params)
        obs, info = self._observe()
        return obs, 0.0, False, False, info

    def _observe(self) -> tuple[dict[str, Any], dict[str, Any]]:
        p = self.params
        noisy = p.camera_noise_mm > 0 or p.camera_noise_rad > 0
        snap = observe(self._state, p, self.np_random if noisy else None)
        obs = {"robot": snap.robot.copy(), "balls": snap.balls.copy(), "held": snap.held}
        return obs, {"snapshot": snap, "t": self._state.t}

    def render(self) -> np.ndarray | None:
        """Top-down image of the true state, (H_px, W_px, 3) uint8 (None without a mode)."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array'")
            return None
        return self._draw(observe(self.state, self.params))

    # ----------------------------------------------------------------------------------
    def _draw(self, snap: Snapshot) -> np.ndarray:
        p, s = self.params, self._scale
        img = np.empty((self._px_y.size, self._px_x.size, 3), dtype=np.uint8)
        img[:] = _FLOOR
        wall = max(1, round(0.006 * max(img.shape)))
        img[:wall], img[-wall:], img[:, :wall], img[:, -wall:] = _WALL, _WALL, _WALL, _WALL
        x, y, h = snap.robot
        L = p.ring_distance
        rx, ry = x + L * np.cos(h), y + L * np.sin(h)
        self._disc(img, x, y, p.robot_radius, _ROBOT)
        self._disc(img, rx, ry, p.ball_radius + 6 / s, _RING, inner=p.ball_radius + 2 / s)
        self._segment(img, (x, y), (x + 0.9 * p.robot_radius * np.cos(h),
                                    y + 0.9 * p.robot_radius * np.sin(h)), 1.2 / s, _HEADING)
        for j, (bx, by) in enumerate(snap.balls, start=1):
            self._disc(img, bx, by, p.ball_radius, BALL_COLOURS[(j - 1) % len(BALL_COLOURS)])
            self._label(img, bx, by, str(j))
        return img

    def _window(self, cx, cy, radius):
        """Row and column slices of the pixels within ``radius`` (mm) of (cx, cy)."""
        s, H = self._scale, self.params.room_height
        c0, c1 = int((cx - radius) * s), int((cx + radius) * s) + 2
        r0, r1 = int((H - cy - radius) * s), int((H - cy + radius) * s) + 2
        return slice(max(r0, 0), max(r1, 0)), slice(max(c0, 0), max(c1, 0))

    def _disc(self, img, cx, cy, radius, colour, inner=0.0) -> None:
        rows, cols = self._window(cx, cy, radius)
        d2 = (self._px_x[cols] - cx) ** 2 + (self._px_y[rows, None] - cy) ** 2
        mask = d2 <= radius**2
        if inner:
            mask &= d2 >= inner**2
        img[rows, cols][mask] = colour

    def _segment(self, img, a, b, half_width, colour) -> None:
        (ax, ay), (bx, by) = a, b
        rows, cols = self._window((ax + bx) / 2, (ay + by) / 2, np.hypot(bx - ax, by - ay) / 2 + 1)
        px, py = self._px_x[cols] - ax, self._px_y[rows, None] - ay
        ux, uy = bx - ax, by - ay
        t = np.clip((px * ux + py * uy) / max(ux * ux + uy * uy, 1e-12), 0.0, 1.0)
        img[rows, cols][(px - t * ux) ** 2 + (py - t * uy) ** 2 <= half_width**2] = colour

    def _label(self, img, cx, cy, text) -> None:
        """Draw ``text`` in the 3 x 5 bitmap font, centred on (cx, cy), in white."""
        k = max(1, int(self.params.ball_radius * self._scale * 1.2 / 5))
        glyph = np.hstack(
            [np.array([int(c) for c in _DIGITS[ch]], dtype=bool).reshape(5, 3) for ch in text]
        )
        glyph = np.kron(glyph, np.ones((k, k), dtype=bool)).astype(bool)
        r0 = int(round((self.params.room_height - cy) * self._scale)) - glyph.shape[0] // 2
        c0 = int(round(cx * self._scale)) - glyph.shape[1] // 2
        r1, c1 = r0 + glyph.shape[0], c0 + glyph.shape[1]
        if r0 < 0 or c0 < 0 or r1 > img.shape[0] or c1 > img.shape[1]:
            return
        img[r0:r1, c0:c1][glyph] = (255, 255, 255)
