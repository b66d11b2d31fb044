"""The READMEs' Python examples run as written (python/README.md is also
the package's PyPI page), so a renamed argument or method fails here first."""

import pathlib
import re

import numpy as np

REPO = pathlib.Path(__file__).resolve().parents[2]


def python_blocks(readme):
    return re.findall(r"```python\n(.*?)```", readme.read_text(), flags=re.S)


def run_blocks(readme):
    namespace = {}
    blocks = python_blocks(readme)
    assert blocks, f"{readme} shows no Python example"
    for block in blocks:
        exec(compile(block, str(readme), "exec"), namespace)
    return namespace


def test_the_package_readme_examples_run(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # the example saves model.json where it runs
    namespace = run_blocks(REPO / "python" / "README.md")
    assert (tmp_path / "model.json").is_file()
    # What the example computes is what its comments say.
    action = np.asarray(namespace["action"])
    # float32, as the action space: 0.8 there is 0.800000011920929.
    assert action.shape == (1,) and abs(action[0]) <= np.float32(0.8)
    assert namespace["mean"].shape == (5,) and namespace["std"].shape == (5,)
    assert (namespace["std"] > 0).all()


def test_the_project_readme_examples_run(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    run_blocks(REPO / "README.md")
    ratio = float(capsys.readouterr().out.strip().splitlines()[-1])
    # After 300 s of learning the hold is near PD^2-T_2's (BENCHMARKS.md).
    assert 0.5 < ratio < 1.5, ratio
