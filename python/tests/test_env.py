"""blimp_rl.BlimpAltitudeEnv: the Gymnasium API, determinism, and the same
flight as the command line's."""

import csv
import subprocess

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import blimp_rl
from blimp_rl import BlimpAltitudeEnv


def test_the_environment_passes_gymnasiums_checker():
    env = BlimpAltitudeEnv()
    check_env(env, skip_render_check=True)
    for mode in ("ansi", "rgb_array"):
        check_env(BlimpAltitudeEnv(render_mode=mode))


def test_make_gives_the_registered_environment_with_the_holds_time_limit():
    env = gymnasium.make("blimp_rl/BlimpAltitude-v0")
    observation, info = env.reset(seed=3)
    assert env.observation_space.contains(observation)
    steps, truncated = 0, False
    while not truncated:
        observation, reward, terminated, truncated, info = env.step(np.array([0.3], dtype=np.float32))
        assert not terminated
        assert reward == pytest.approx(-abs(float(observation[0])), abs=1e-6)
        steps += 1
    # The hold of `blimp learn`: 180 s at the default period, whatever it is.
    assert steps * blimp_rl.default_control_period_s() == pytest.approx(180.0)
    assert info["t_s"] == pytest.approx(180.0)


def test_a_step_lasts_the_decision_period_given_and_a_bad_one_is_named():
    default = BlimpAltitudeEnv()
    assert default.control_period_s == pytest.approx(blimp_rl.default_control_period_s())
    # The hold decides more often than learning does, at most once a reading.
    assert default.hold_decision_period_s < default.control_period_s
    fast = BlimpAltitudeEnv(decision_period_s=default.hold_decision_period_s)
    assert fast.control_period_s == pytest.approx(default.hold_decision_period_s)
    _, info = fast.reset(seed=1)
    _, _, _, _, info = fast.step(np.array([0.3], dtype=np.float32))
    assert info["t_s"] == pytest.approx(default.hold_decision_period_s)
    # 0.25 s at 10 Hz would step 0.3 s; 0.05 s would step one 0.1 s reading.
    for bad in (0.0, -1.0, float("nan"), 11.0, 0.25, 0.05):
        with pytest.raises(ValueError, match="decision_period_s"):
            BlimpAltitudeEnv(decision_period_s=bad)


def rollout(env, seed, actions):
    observation, _ = env.reset(seed=seed)
    trajectory = [observation]
    for action in actions:
        observation, *_ = env.step(np.array([action], dtype=np.float32))
        trajectory.append(observation)
    return np.array(trajectory)


def test_a_seed_gives_one_trajectory():
    # 40 s of flight from the floor, long enough for the late climb to lift off.
    steps = int(round(40.0 / blimp_rl.default_control_period_s()))
    actions = np.linspace(-0.8, 0.8, steps) ** 3
    a = rollout(BlimpAltitudeEnv(), 11, actions)
    b = rollout(BlimpAltitudeEnv(), 11, actions)
    c = rollout(BlimpAltitudeEnv(), 12, actions)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_the_same_seed_and_commands_fly_what_blimp_sim_flies(blimp_binary, tmp_path):
    seed, command, seconds = 7, 0.5, 40
    subprocess.run(
        [
            str(blimp_binary), "sim", "--controller", f"constant:{command}",
            "--seconds", str(seconds), "--seed", str(seed), "--out", str(tmp_path / "sim"),
        ],
        check=True,
        capture_output=True,
    )
    with open(tmp_path / "sim" / "trace.csv", newline="") as f:
        rows = {round(float(r["t_s"]), 6): r for r in csv.DictReader(f)}
    env = BlimpAltitudeEnv()
    env.reset(seed=seed)
    steps = int(round(seconds / env.control_period_s))
    compared = 0
    for _ in range(steps):
        observation, _, _, _, info = env.step([command])
        row = rows[round(info["t_s"], 6)]
        assert info["true_height_m"] == pytest.approx(float(row["true_height_m"]), abs=1e-12)
        assert observation[1] == pytest.approx(float(row["est_velocity_mps"]), abs=1e-6)
        compared += 1
    assert compared == steps
    assert info["true_height_m"] > 1.0, "the blimp lifted off"


def test_a_config_from_a_dict_or_a_file_is_validated_by_name(tmp_path):
    with pytest.raises(ValueError, match="rate_hz"):
        BlimpAltitudeEnv(config={"sim": {"sensor": {"rate_hz": 0}}})
    with pytest.raises(ValueError, match="no_such_field"):
        BlimpAltitudeEnv(config={"flight": {"no_such_field": 1}})
    path = tmp_path / "period.toml"
    # The paper's period, not the default's, so that the file is seen to count.
    assert blimp_rl.default_control_period_s() != pytest.approx(1.0)
    path.write_text("[learn]\ncontrol_period_s = 1.0\n")
    env = BlimpAltitudeEnv(config=str(path))
    assert env.control_period_s == pytest.approx(1.0)
    env.reset(seed=0)
    _, _, _, _, info = env.step([0.0])
    assert info["t_s"] == pytest.approx(1.0)
    assert "control_period_s = 1.0" in blimp_rl.check_config(path)
    with pytest.raises(ValueError, match="gamma"):
        blimp_rl.check_config({"learn": {"gamma": 1.5}})


def test_a_collision_terminates_only_when_asked():
    for terminate in (False, True):
        env = BlimpAltitudeEnv(terminate_on_collision=terminate)
        env.reset(seed=1)
        ended = None
        for step in range(120):
            _, _, terminated, _, info = env.step([0.8])
            if terminated:
                ended = step
                break
        if terminate:
            assert ended is not None and info["collisions"] == 1
        else:
            assert ended is None and info["collisions"] >= 1


def test_renders_are_a_text_line_and_an_altitude_strip():
    env = BlimpAltitudeEnv(render_mode="ansi")
    env.reset(seed=0)
    env.step([0.5])
    text = env.render()
    assert text.startswith("t ") and "contacts 0" in text
    env = BlimpAltitudeEnv(render_mode="rgb_array")
    env.reset(seed=0)
    for _ in range(5):
        env.step([0.5])
    image = env.render()
    assert image.shape == (160, 480, 3) and image.dtype == np.uint8
    assert (image != 255).any()


def test_bad_actions_and_order_are_refused():
    env = BlimpAltitudeEnv()
    with pytest.raises(RuntimeError, match="reset"):
        env.step([0.0])
    env.reset(seed=0)
    with pytest.raises(ValueError, match="not a number"):
        env.step([float("nan")])
    # Out of range is clamped, as the CLI's flight loop clamps.
    _, _, _, _, info = env.step([5.0])
    assert info["command"] == pytest.approx(0.8)
