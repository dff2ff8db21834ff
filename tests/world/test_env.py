"""BallRoomEnv: Gymnasium conformance, seeding, registration, rendering."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import bayesteach.world
from bayesteach.snapshot import Snapshot
from bayesteach.world import ENV_ID, MAX_EPISODE_STEPS, register_env
from bayesteach.world.env import BALL_COLOURS, BallRoomEnv
from bayesteach.world.physics import Action, WorldParams, ring_point

from .conftest import assert_valid

# The drive Box is in physical units (mm/s, rad/s) on purpose; Gymnasium recommends [-1, 1].
EXPECTED_WARNINGS = ("symmetric and normalized", "Not able to test alternative render modes")


def _checked(env) -> None:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env)
    unexpected = [str(w.message) for w in caught
                  if not any(e in str(w.message) for e in EXPECTED_WARNINGS)]  # fmt: skip
    assert unexpected == []


@pytest.mark.parametrize(
    "params",
    [None, WorldParams(n_balls=5), WorldParams(camera_noise_mm=5.0, camera_noise_rad=0.03)],
    ids=["default", "five-balls", "noisy-camera"],
)
@pytest.mark.parametrize("render_mode", [None, "rgb_array"])
def test_check_env_unwrapped(params, render_mode):
    _checked(BallRoomEnv(params=params, render_mode=render_mode))


def test_check_env_via_make():
    env = gym.make(ENV_ID, render_mode="rgb_array")
    assert isinstance(env.unwrapped, BallRoomEnv)
    assert env.spec.max_episode_steps == MAX_EPISODE_STEPS
    _checked(env.unwrapped)
    env.close()


def test_registration_is_idempotent():
    assert ENV_ID in gym.registry
    assert register_env() is False
    assert gym.registry[ENV_ID].entry_point == "bayesteach.world.env:BallRoomEnv"
    assert bayesteach.world.ENV_ID == "bayesteach/BallRoom-v0"


def test_make_passes_params_and_truncates():
    env = gym.make(ENV_ID, params=WorldParams(n_balls=4), max_episode_steps=5)
    obs, _ = env.reset(seed=0)
    assert obs["balls"].shape == (4, 2)
    flags = [env.step({"drive": np.zeros(2), "release": 0})[3] for _ in range(5)]
    assert flags == [False] * 4 + [True]


def _rollout(seed, n=200):
    env = BallRoomEnv(params=WorldParams(camera_noise_mm=3.0))
    obs, _ = env.reset(seed=seed)
    env.action_space.seed(seed)
    out = [obs]
    for _ in range(n):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert reward == 0.0 and not terminated and not truncated
        out.append(obs)
    return out, env


def test_same_seed_same_trajectory():
    a, _ = _rollout(11)
    b, _ = _rollout(11)
    c, _ = _rollout(12)
    for oa, ob in zip(a, b, strict=True):
        assert np.array_equal(oa["robot"], ob["robot"]) and np.array_equal(oa["balls"], ob["balls"])
        assert oa["held"] == ob["held"]
    assert not np.array_equal(a[-1]["robot"], c[-1]["robot"])


def test_step_info_and_true_state():
    env = BallRoomEnv()
    obs, info = env.reset(seed=3)
    assert isinstance(info["snapshot"], Snapshot) and info["t"] == 0.0
    obs, _, _, _, info = env.step(Action(200.0, 0.5))
    assert info["t"] == pytest.approx(0.05)
    assert np.array_equal(obs["robot"], info["snapshot"].robot)  # noise-free camera
    assert env.state.speed > 0
    assert_valid(env.state, env.params)


def test_reset_options_set_the_layout():
    env = BallRoomEnv()
    obs, _ = env.reset(
        seed=0,
        options={"robot": [1000.0, 1000.0, 0.0], "balls": [[500, 500], [2000, 2000], [400, 2600]],
                 "held": 3},
    )  # fmt: skip
    assert obs["held"] == 3
    np.testing.assert_allclose(obs["balls"][2], ring_point(obs["robot"], env.params))
    with pytest.raises(ValueError, match="unknown reset options"):
        env.reset(options={"robots": [0, 0, 0]})


def test_step_before_reset_and_bad_arguments():
    with pytest.raises(RuntimeError, match="reset"):
        BallRoomEnv().step(Action())
    with pytest.raises(ValueError, match="render_mode"):
        BallRoomEnv(render_mode="human")
    with pytest.raises(ValueError, match="render_size"):
        BallRoomEnv(render_size=8)


def test_render_draws_room_robot_and_distinct_balls():
    env = BallRoomEnv(render_mode="rgb_array", render_size=300)
    env.reset(seed=0, options={"robot": [1500.0, 1500.0, 0.0],
                               "balls": [[500, 500], [2500, 2500], [500, 2500]]})  # fmt: skip
    img = env.render()
    assert img.shape == (300, 300, 3) and img.dtype == np.uint8
    colours = {tuple(c) for c in img.reshape(-1, 3)}
    for j in range(3):
        assert BALL_COLOURS[j] in colours
    # ball 1 at (500, 500) mm is in the lower left: rows count down from the top
    row, col = int((3000 - 500) * 0.1), int(500 * 0.1)
    assert tuple(img[row, col]) in (BALL_COLOURS[0], (255, 255, 255))
    assert len(set(BALL_COLOURS)) == len(BALL_COLOURS)
    with pytest.warns(UserWarning, match="render_mode"):
        assert BallRoomEnv().render() is None  # no render mode
