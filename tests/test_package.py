"""Packaging: one ot_bench namespace, data files included, normal and editable installs import."""

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import gymnasium as gym

import ot_bench

ROOT = Path(__file__).resolve().parents[1]


def test_importing_registers_every_environment_id():
    for task_id in ot_bench.task_ids():
        world, task = ot_bench.resolve(task_id)
        assert world.env_id(task) in gym.registry


def test_this_install_maps_the_folders_into_the_ot_bench_namespace():
    import ot_bench.baselines
    import ot_bench.envs.craft
    import ot_bench.leaderboard

    assert Path(ot_bench.envs.craft.__file__).parent.name == "craft"
    assert Path(ot_bench.baselines.__file__).parent.name == "baselines"
    assert Path(ot_bench.leaderboard.__file__).parent.name == "leaderboard"


def test_a_built_wheel_holds_one_namespace_and_imports_from_a_normal_install(tmp_path):
    source = tmp_path / "source"  # a copy, so that the build leaves nothing in the checkout
    source.mkdir()
    for name in ("setup.cfg", "pyproject.toml", "README.md"):
        shutil.copy(ROOT / name, source / name)
    for folder in ("ot_bench", "envs", "baselines", "leaderboard"):
        shutil.copytree(ROOT / folder, source / folder, ignore=shutil.ignore_patterns("__pycache__"))
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", tmp_path, source],
        check=True,
        capture_output=True,
    )
    (wheel,) = tmp_path.glob("ot_bench-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    assert all(name.startswith(("ot_bench/", "ot_bench-")) for name in names), names
    assert "ot_bench/envs/craft/rules.toml" in names and "ot_bench/envs/craft/engine.py" in names
    assert "ot_bench/baselines/__init__.py" in names and "ot_bench/leaderboard/__init__.py" in names

    site = tmp_path / "site"
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", site, wheel],
        check=True,
        capture_output=True,
    )
    probe = (
        "import importlib.util, gymnasium, ot_bench.envs.craft as craft;"
        "assert importlib.util.find_spec('envs') is None;"
        "env = gymnasium.make('ot_bench/Craft-GetGold-v0'); env.reset(seed=0); env.step(4);"
        "print(craft.__file__)"
    )
    result = subprocess.run(
        [sys.executable, "-c", probe],
        cwd=tmp_path,
        env={"PYTHONPATH": str(site), "PATH": ""},
        capture_output=True,
        text=True,
        check=True,
    )
    assert result.stdout.strip().startswith(str(site))
