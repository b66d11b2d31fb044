"""blimp_rl.GpMonteCarlo: the learner of `blimp learn`, from Python."""

import json
import subprocess

import numpy as np
import pytest

from blimp_rl import BlimpAltitudeEnv, GpMonteCarlo


def run(binary, *args):
    return subprocess.run([str(binary), *map(str, args)], check=True, capture_output=True, text=True)


def test_learning_in_python_learns_the_model_blimp_learn_learns(blimp_binary, tmp_path):
    seed, seconds = 5, 120
    learner = GpMonteCarlo(seed=seed)
    flown = learner.learn(BlimpAltitudeEnv(), seconds=seconds)
    assert flown["seconds"] == pytest.approx(seconds)
    assert flown["samples"] > 50 and flown["returns"] > 50
    learner.save(tmp_path / "python.json")
    run(blimp_binary, "learn", "--seed", seed, "--seconds", seconds, "--hold-seconds", 10,
        "--out", tmp_path / "cli")
    ours = json.loads((tmp_path / "python.json").read_text())
    theirs = json.loads((tmp_path / "cli" / "model.json").read_text())
    assert ours["gp"]["targets"] == theirs["gp"]["targets"]
    assert ours == theirs


def test_a_model_learned_in_python_flies_with_blimp_eval(blimp_binary, tmp_path):
    learner = GpMonteCarlo(seed=2)
    learner.learn(BlimpAltitudeEnv(), seconds=60)
    learner.save(tmp_path / "model.json")
    out = run(blimp_binary, "eval", "--controller", f"model:{tmp_path / 'model.json'}",
              "--seconds", 30, "--seeds", 2, "--json")
    result = json.loads(out.stdout)
    assert "model" in json.dumps(result)


def test_a_model_from_blimp_learn_loads_and_predicts_under_the_safety_rule(blimp_binary, tmp_path):
    run(blimp_binary, "learn", "--seed", 1, "--seconds", 60, "--hold-seconds", 10, "--out", tmp_path)
    frozen = GpMonteCarlo.load(tmp_path / "model.json")
    assert not frozen.learning and frozen.samples > 20
    action, state = frozen.predict(np.array([0.1, 0.0]))
    assert state is None and action.shape == (1,) and -0.8 <= action[0] <= 0.8
    batch, _ = frozen.predict(np.array([[-1.8, 0.0], [1.8, 0.0], [0.0, 0.0]]))
    assert batch.shape == (3, 1)
    # Beyond the 1.5 m band only actions back towards the target are allowed.
    assert batch[0, 0] > 0 and batch[1, 0] < 0
    grid = frozen.policy_grid(np.linspace(-2, 2, 9), np.linspace(-0.3, 0.3, 5))
    assert grid.shape == (9, 5) and np.all(np.abs(grid) <= 0.8)
    assert grid[4, 2] == pytest.approx(frozen.predict([0.0, 0.0])[0][0])


def test_a_time_limited_env_is_flown_whole_and_says_so():
    import gymnasium

    seed, seconds = 3, 300
    env = gymnasium.make("blimp_rl/BlimpAltitude-v0")
    with pytest.warns(UserWarning, match="TimeLimit"):
        flown = GpMonteCarlo(seed=seed).learn(env, seconds=seconds)
    whole = GpMonteCarlo(seed=seed).learn(BlimpAltitudeEnv(), seconds=seconds)
    assert flown["episodes"] == 1
    assert flown == whole
    inner = gymnasium.wrappers.TimeLimit(BlimpAltitudeEnv(), max_episode_steps=10)
    with pytest.raises(ValueError, match="inside the env's wrappers"):
        GpMonteCarlo(seed=seed).learn(gymnasium.wrappers.RecordEpisodeStatistics(inner), seconds=30)


def test_step_wise_use_and_bad_input():
    learner = GpMonteCarlo(seed=0)
    env = BlimpAltitudeEnv()
    observation, info = env.reset(seed=0)
    for _ in range(30):
        action = learner.act(observation, info)
        assert env.action_space.contains(action)
        observation, reward, *_, info = env.step(action)
        learner.observe(reward)
    assert len(learner.rewards) == 30 and learner.samples > 0
    with pytest.raises(ValueError, match="not finite"):
        learner.act(np.array([np.nan, 0.0]))
    with pytest.raises(ValueError, match="gamma"):
        GpMonteCarlo(config={"learn": {"gamma": 2.0}})
    with pytest.raises(ValueError, match="model"):
        GpMonteCarlo.load("/dev/null")


def test_a_hold_in_python_scores_as_blimp_learn_scores_it(blimp_binary, tmp_path):
    from blimp_rl import hold

    seed, seconds = 3, 120
    learner = GpMonteCarlo(seed=seed)
    learner.learn(BlimpAltitudeEnv(), seconds=seconds)
    learner.freeze()
    # The learner's exact commands (float64), as the CLI applies them.
    scored = hold(lambda observation, info: learner.act(observation, info, np.float64), seed)
    run(blimp_binary, "learn", "--seed", seed, "--seconds", seconds, "--out", tmp_path)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert scored["rms_error_m"] == pytest.approx(summary["hold_rms_error_m"], rel=1e-12)
    assert scored["pd2t2"]["rms_error_m"] == pytest.approx(summary["pd2t2_hold_rms_error_m"], rel=1e-12)
    assert scored["ratio"] == pytest.approx(summary["hold_ratio_to_pd2t2"], rel=1e-12)
    assert scored["collisions"] == summary["hold_collisions"]
