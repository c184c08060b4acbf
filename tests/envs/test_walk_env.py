"""The Gymnasium walk environment: API conformance, seeding, a rollout, rendering."""

from __future__ import annotations

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

from locoadapt.envs import WALK_ENV_ID  # noqa: E402
from locoadapt.envs.walk_env import MorfWalkEnv  # noqa: E402
from locoadapt.errors import UserError  # noqa: E402


def test_check_env():
    from gymnasium.utils.env_checker import check_env

    env = MorfWalkEnv()
    check_env(env, skip_render_check=True)
    env.close()


def test_registered():
    env = gymnasium.make(WALK_ENV_ID, max_steps=5)
    obs, _ = env.reset(seed=1)
    assert obs.shape == (48,)            # MORF: 18 + 18 + 3 + 3 + 6
    env.close()


def test_same_seed_same_obs():
    env = MorfWalkEnv()
    a, _ = env.reset(seed=123)
    b, _ = env.reset(seed=123)
    c, _ = env.reset(seed=124)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert a.dtype == np.float32 and env.observation_space.contains(a)


def test_random_rollout_truncates():
    env = MorfWalkEnv(max_steps=30)
    env.action_space.seed(0)
    obs, _ = env.reset(seed=0)
    total, steps, done = 0.0, 0, False
    while not done:
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample() * 0.3)
        assert np.isfinite(reward) and env.observation_space.contains(obs)
        total += reward
        steps += 1
        done = terminated or truncated
    assert steps == 30 and truncated and not terminated
    assert set(info["reward_terms"]) == {"forward_velocity", "tilt", "action"}
    assert info["time_s"] == pytest.approx(30 / 60)


def test_render_rgb_array():
    env = MorfWalkEnv(render_mode="rgb_array", width=160, height=120)
    env.reset(seed=0)
    env.step(np.zeros(18, dtype=np.float32))
    try:
        frame = env.render()
    except UserError as err:
        pytest.skip(f"offscreen rendering unavailable: {err}")
    finally:
        env.close()
    assert frame.shape == (120, 160, 3) and frame.dtype == np.uint8
    assert frame.std() > 5


def test_check_env_with_render():
    from gymnasium.utils.env_checker import check_env

    env = gymnasium.make(WALK_ENV_ID, render_mode="rgb_array", width=64, height=48).unwrapped
    env.reset(seed=0)
    try:
        env.render()
    except UserError as err:
        pytest.skip(f"offscreen rendering unavailable: {err}")
    check_env(env)
    env.close()


def test_import_locoadapt_without_gymnasium():
    import subprocess
    import sys

    code = ("import sys; sys.modules['gymnasium'] = None; import locoadapt, locoadapt.envs; "
            "print(locoadapt.envs.gymnasium is None)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "True"


def test_check_env_without_an_opengl_context():
    """With render_mode=None the env passes the full check_env (render check included)
    in a process that cannot create an OpenGL context (GLX without a display): it then
    declares no render modes, so the checker makes none."""
    import os
    import subprocess
    import sys

    code = ("import gymnasium, locoadapt.envs\n"
            "from gymnasium.utils.env_checker import check_env\n"
            "env = gymnasium.make(locoadapt.envs.WALK_ENV_ID, max_steps=20).unwrapped\n"
            "check_env(env)\n"
            "print(env.metadata['render_modes'])\n")
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env["MUJOCO_GL"] = "glx"
    out = subprocess.run([sys.executable, "-W", "error", "-c", code], capture_output=True,
                         text=True, env=env, timeout=600)   # failsafe; ~5 s idle
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip() == "[]" and not out.stderr.strip(), out.stderr
