"""A world of one's own on the public API: the contract checked at registration, worlds found through their
``ot_bench.worlds`` entry points and used by every command, a broken plugin reported in one line, a world's own
learner defaults, hierarchies from data."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from ot_bench import Hierarchy, World, WorldContractError, registry
from ot_bench.baselines.learner import default_config

OT_BENCH = Path(sys.executable).with_name("ot-bench")  # the console script of this interpreter's environment

# A corridor of 8 cells: walk right to the end.  Level 1 learns "walk" over one instant template ("be in the middle",
# granted by the env's own state setter) and the primitives; level 2 learns "reach-middle" with the primitives.
CORRIDOR = '''
"""A user's world on ot-bench's public API only: a corridor, walked to its end."""
import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ot_bench import Hierarchy, InstantTemplate, Protocol, World

LENGTH, MIDDLE = 8, 4


class Corridor(gym.Env):
    action_names = ("left", "right")

    def __init__(self, task="walk"):
        self.task_name, self.goal = task, LENGTH - 1 if task == "walk" else MIDDLE
        self.observation_space = spaces.Box(0, 1, (LENGTH,), np.float32)
        self.action_space = spaces.Discrete(2)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.position, self.elapsed_steps = 0, 0
        return self._observe(), {"is_success": False}

    def step(self, action):
        self.position = int(np.clip(self.position + (1 if action == 1 else -1), 0, LENGTH - 1))
        return self._result()

    def instant_step(self, outcome):  # the state setter: "middle" puts the walker there at once
        if outcome == "middle":
            self.position = MIDDLE
        return self._result()

    def _result(self):
        self.elapsed_steps += 1
        success = self.position == self.goal
        truncated = self.elapsed_steps >= 40 and not success
        return self._observe(), float(success), success, truncated, {"is_success": success}

    def _observe(self):
        return np.eye(LENGTH, dtype=np.float32)[self.position]


def at_middle(world):
    return world.position == MIDDLE


def at_end(world):
    return world.position == LENGTH - 1


NODES = {"walk": {"templates": ["reach-middle"], "primitives": True, "gamma": 0.9},
         "reach-middle": {"gamma": 0.9}}
TEMPLATES = {"reach-middle": InstantTemplate("be in the middle", at_middle, 20, outcome="middle"),
             "walk": InstantTemplate("be at the end", at_end, 40, outcome=None)}
IDS = {"walk": "corridor/Walk-v0", "reach-middle": "corridor/ReachMiddle-v0"}
for task, env_id in IDS.items():
    if env_id not in gym.registry:
        gym.register(env_id, entry_point=Corridor, kwargs={"task": task})


class Expert:
    def __init__(self, env):
        self.node = getattr(env, "node", None)

    def act(self, observation):
        return 0 if self.node is not None and self.node.subtasks else 1


def hyperparameters():
    """The learners' regime of Craft, on this world's env (which takes no arguments)."""
    from importlib.resources import files
    from ot_bench.data import load_toml

    craft = load_toml(files("ot_bench.baselines") / "configs" / "hierarchical" / "craft.toml")
    return {**craft, "env": {}, "eval_every": 500, "eval_episodes": 5, "n_envs": 2, "call_starts": 0.0}


WORLD = World(
    name="corridor",
    description="a corridor: walk to its end",
    tasks=("walk",),
    env_id=IDS.__getitem__,
    hierarchy=lambda task: Hierarchy.from_data("corridor", task, NODES),
    template=TEMPLATES.__getitem__,
    max_steps=lambda task: 40,
    protocol=Protocol(episodes=5, eval_every=500, budget=2000, threshold=0.9),
    expert=Expert,
    learner_configs={"hierarchical": hyperparameters()},
)
BAD = World(**{**WORLD.__dict__, "name": "bad", "protocol": None})
'''

BROKEN = 'raise ImportError("this plugin needs a module that is not installed")\n'


def plugin_folder(tmp_path: Path, entries: dict[str, str], modules: dict[str, str]) -> Path:
    """A folder as ``pip install --target`` leaves a package that declares ``ot_bench.worlds`` entry points."""
    folder = tmp_path / "site"
    folder.mkdir(exist_ok=True)
    for name, source in modules.items():
        path = folder / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(source)
    info = folder / "their_worlds-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: their-worlds\nVersion: 1.0\n")
    lines = "".join(f"{name} = {value}\n" for name, value in entries.items())
    (info / "entry_points.txt").write_text(f"[ot_bench.worlds]\n{lines}")
    return folder


def console(*argv: str, path: Path, cwd: Path) -> subprocess.CompletedProcess:
    environment = {**os.environ, "PYTHONPATH": str(path), "OMP_NUM_THREADS": "1", "TQDM_DISABLE": "1"}
    return subprocess.run([str(OT_BENCH), *argv], capture_output=True, text=True, env=environment, cwd=cwd)


# -- the contract -----------------------------------------------------------------------------------------------


@pytest.fixture
def corridor(tmp_path, monkeypatch):
    """The corridor world's module, imported here (its Gymnasium ids registered), its world not registered."""
    (tmp_path / "corridor_world.py").write_text(CORRIDOR)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(registry, "_WORLDS", dict(registry._WORLDS))  # what a test registers goes with it
    import corridor_world

    yield corridor_world
    sys.modules.pop("corridor_world", None)


def test_a_world_that_meets_the_contract_registers_and_its_tasks_resolve(corridor):
    registry.register_world(corridor.WORLD)
    registry.register_world(corridor.WORLD)  # the same world again: nothing changes
    assert registry.resolve("corridor/walk") == (corridor.WORLD, "walk") and "corridor/walk" in registry.task_ids()
    smdp = registry.make("corridor/walk", level=1)
    assert smdp.action_names == ("be in the middle", "left", "right")
    smdp.reset(seed=0)
    assert smdp.step(0)[4]["duration"] == 1 and smdp.env.unwrapped.position == 4  # granted in one step
    with pytest.raises(ValueError, match="world name 'corridor' is taken by another world"):
        registry.register_world(World(**{**corridor.WORLD.__dict__, "description": "another corridor"}))


def test_the_contract_names_every_problem(corridor):
    def template(task):
        raise KeyError(task)

    broken = World(
        **{**corridor.WORLD.__dict__, "name": "broken", "protocol": {"episodes": 5}, "template": template,
           "env_id": lambda task: f"corridor/{task}-v9", "max_steps": lambda task: 0, "learner_configs": {"flat": 3}}
    )  # fmt: skip
    with pytest.raises(WorldContractError) as refused:
        registry.register_world(broken)
    message = str(refused.value)
    assert message.startswith("world 'broken' does not meet the world contract (ot_bench.World):")
    assert "protocol is missing: an ot_bench.evaluation.Protocol" in message
    assert "learner_configs['flat'] must be a table or a TOML file's path, not 3" in message
    assert "broken" not in {w.name for w in registry.worlds()}
    broken = World(**{**broken.__dict__, "protocol": corridor.WORLD.protocol, "learner_configs": {}})
    with pytest.raises(WorldContractError) as refused:
        registry.register_world(broken)
    message = str(refused.value)
    assert "env_id('walk') gives 'corridor/walk-v9', which is not a registered Gymnasium id" in message
    assert "env_id('reach-middle') (a node of walk's hierarchy) gives 'corridor/reach-middle-v9'" in message
    assert "max_steps('walk') gives 0: a positive whole number of steps" in message
    assert (
        "template('reach-middle') raised KeyError: 'reach-middle' (a template of walk in walk's hierarchy)" in message
    )
    for field, value, expected in (
        ("name", "a/b", "name 'a/b' is no name"),
        ("tasks", (), "tasks must be a tuple of task names, at least one"),
        ("hierarchy", None, "hierarchy is missing: a function of the task name"),
        ("expert", "scripted", "expert must be a function or None, not 'scripted'"),
    ):
        with pytest.raises(WorldContractError, match=expected):
            registry.register_world(World(**{**corridor.WORLD.__dict__, field: value}))
    with pytest.raises(TypeError, match="missing 1 required keyword-only argument: 'protocol'"):
        World(**{key: value for key, value in corridor.WORLD.__dict__.items() if key != "protocol"})
    with pytest.raises(TypeError, match=r"register_world takes an ot_bench\.registry\.World"):
        registry.register_world(corridor)


def test_a_world_ships_its_learners_defaults_and_a_world_without_them_is_told_how(corridor):
    registry.register_world(corridor.WORLD)
    config = default_config(("hierarchical",), "corridor", "ours")
    assert config["eval_every"] == 500 and config["env"] == {}
    assert default_config(("hierarchical",), "craft", "ours")["env"] == {"coarse": True}  # the learner's own file
    with pytest.raises(ValueError, match=r"learner 'flat-dqn' does not apply to the corridor world; it learns in: "
                       r"craft, football, stacking \(a world ships its own defaults for it as "
                       r"learner_configs=\{'flat': \.\.\.\}\)"):  # fmt: skip
        default_config(("flat",), "corridor", "flat-dqn")


def test_a_learner_s_own_table_lays_its_values_over_its_family_s(corridor):
    table = {**corridor.hyperparameters(), "learners": {"ours": {"refine_in": "levels", "nodes": {"*": {"hidden": 8}}}}}
    registry.register_world(World(**{**corridor.WORLD.__dict__, "learner_configs": {"hierarchical": table}}))
    ours, ovi = (default_config(("hierarchical",), "corridor", name) for name in ("ours", "ovi"))
    assert (ours["refine_in"], ours["nodes"]) == ("levels", {"*": {"hidden": 8}})
    assert (ovi["refine_in"], ovi["nodes"]) == (table["refine_in"], table["nodes"]) and "learners" not in ovi
    table["learners"]["ours"]["refine_where"] = "composed"
    registry._WORLDS.pop("corridor")  # the fixture's copy: the world registers again with the mistake
    registry.register_world(World(**{**corridor.WORLD.__dict__, "learner_configs": {"hierarchical": table}}))
    with pytest.raises(ValueError, match=r"hierarchical/corridor: unknown settings \['refine_where'\] in "
                       r"\[learners\.ours\]"):  # fmt: skip
        default_config(("hierarchical",), "corridor", "ovi")
    for learners, error in (({"our": {"refine_in": "levels"}}, r"\[learners\.our\] names no learner of the "
                             r"hierarchical family; valid: her, ours, ovi"),
                            ({"ours": "composed"}, r"'learners' must hold one table per learner, \[learners\.NAME\]; "
                             r"NAME one of: her, ours, ovi")):  # fmt: skip
        registry._WORLDS.pop("corridor")
        table = {**corridor.hyperparameters(), "learners": learners}
        registry.register_world(World(**{**corridor.WORLD.__dict__, "learner_configs": {"hierarchical": table}}))
        with pytest.raises(ValueError, match=rf"hierarchical/corridor: {error}"):
            default_config(("hierarchical",), "corridor", "ovi")  # a misspelt name fails every learner


def test_a_hierarchy_from_data():
    nodes = {"root": {"templates": ["a", "b"], "gamma": 0.9, "horizon": 5}, "a": {"gamma": 0.8, "reward": "root"}}
    hierarchy = Hierarchy.from_data("w", "root", nodes)
    assert [[n.task for n in level] for level in hierarchy.levels] == [["root"], ["a"]]
    root, a = hierarchy.node("root"), hierarchy.node("a")
    assert (root.subtasks, root.primitives, root.template_gamma) == (("a", "b"), False, pytest.approx(0.9**5))
    assert (a.subtasks, a.primitives, a.gamma) == ((), True, 0.8)  # b has no table: a fixed controller
    assert (root.reward, a.reward) == ("termination", "root")
    for bad, expected in (
        ({"root": {"gamma": 0.9, "discount": 1}}, r"hierarchy node 'root': unknown keys \['discount'\]"),
        ({"root": {"templates": ["a"]}}, "hierarchy node 'root' has no gamma"),
        ({"root": {"primitives": False, "gamma": 0.9}}, "hierarchy node 'root' learns with nothing"),
        ({"a": {"gamma": 0.9}}, "have no table for the root task 'root'"),
        ({"root": {"gamma": 0.9, "reward": "goals"}}, "node 'root': unknown reward 'goals'; valid: termination, root"),
    ):
        with pytest.raises(ValueError, match=expected):
            Hierarchy.from_data("w", "root", bad)


# -- plugins: found by entry points, every command ----------------------------------------------------------------


@pytest.mark.slow
def test_an_installed_world_appears_in_every_command(tmp_path):
    site = plugin_folder(tmp_path, {"corridor": "corridor_world:WORLD"}, {"corridor_world.py": CORRIDOR})
    here = tmp_path / "work"
    here.mkdir()
    listed = console("list", "corridor", path=site, cwd=here)
    assert listed.returncode == 0 and listed.stderr == "", listed.stderr
    assert "corridor/walk" in listed.stdout and "level 2: reach-middle primitives" in listed.stdout
    assert "level 1: walk {be in the middle} + primitives" in listed.stdout
    demo = console("demo", "corridor/walk", "--quiet", path=site, cwd=here)
    assert demo.returncode == 0 and demo.stdout.startswith("solved in 7 primitive steps"), demo.stdout + demo.stderr

    trained = console("train", "corridor/walk", "--learner", "ours", "--budget", "1500", "--out", "run", path=site,
                      cwd=here)  # fmt: skip
    assert trained.returncode == 0, trained.stderr[-3000:]
    assert {"config.json", "curve.csv", "metrics.json"} <= {p.name for p in (here / "run").iterdir()}
    assert "ours on corridor/walk, seed 0" in trained.stdout

    evaluated = console("evaluate", "corridor/walk", "--agent", "ot_bench.agents:random_agent", "--out", "random.json",
                        path=site, cwd=here)  # fmt: skip
    assert evaluated.returncode == 0 and (here / "random.json").exists(), evaluated.stderr[-3000:]
    board = console("leaderboard", "corridor/walk", "--runs", "run", "random.json", path=site, cwd=here)
    assert board.returncode == 0 and "ours" in board.stdout and "random_agent" in board.stdout, board.stderr[-3000:]

    swept = console("sweep", "--tasks", "corridor", "--learners", "ours", "flat-dqn", "--seeds", "0", "--budget",
                    "500", "--out", "swept", "--jobs", "1", path=site, cwd=here)  # fmt: skip
    assert swept.returncode == 0, swept.stdout[-2000:] + swept.stderr[-2000:]
    assert "left out: corridor/walk flat-dqn: learner 'flat-dqn' does not apply to the corridor world" in swept.stdout
    assert (here / "swept" / "corridor-walk" / "ours" / "seed0" / "metrics.json").exists()


def test_a_broken_plugin_is_one_line_and_the_other_worlds_still_load(tmp_path):
    entries = {"broken": "broken_world:WORLD", "corridor": "corridor_world:WORLD", "misnamed": "corridor_world:WORLD",
               "bad": "corridor_world:BAD"}  # fmt: skip
    site = plugin_folder(tmp_path, entries, {"corridor_world.py": CORRIDOR, "broken_world.py": BROKEN})
    listed = console("list", path=site, cwd=tmp_path)
    assert listed.returncode == 0, listed.stderr
    assert all(task in listed.stdout for task in ("craft/get-gold", "stacking/stack-3", "corridor/walk"))
    problems = listed.stderr.strip().splitlines()
    assert len(problems) == 3, problems  # one line each
    assert problems[0] == (
        "ot-bench: skipped world plugin 'bad' (corridor_world:BAD, from their-worlds 1.0) WorldContractError: world "
        "'bad' does not meet the world contract (ot_bench.World): - protocol is missing: an "
        "ot_bench.evaluation.Protocol (episodes, eval_every, budget, threshold), e.g. Protocol.from_file of the "
        "world's data file; got None"
    )
    assert problems[1] == (
        "ot-bench: skipped world plugin 'broken' (broken_world:WORLD, from their-worlds 1.0) ImportError: this plugin "
        "needs a module that is not installed"
    )
    assert problems[2].startswith("ot-bench: skipped world plugin 'misnamed' (corridor_world:WORLD, from ")
    assert "names the world 'corridor': the entry point's name must be the world's" in problems[2]
    train = console("train", "broken/x", "--learner", "ours", path=site, cwd=tmp_path)
    assert train.returncode == 2 and train.stderr.strip().splitlines()[-1].endswith(
        "(left out: world plugin 'broken' (broken_world:WORLD, from their-worlds 1.0) ImportError: this plugin needs "
        "a module that is not installed)"
    )


def test_a_plugin_whose_package_imports_ot_bench_first_still_loads(tmp_path):
    """The package imports ot-bench at its top, which looks the entry point up while the package is half imported."""
    package = {"corridor_pkg/__init__.py": "from .world import WORLD\n", "corridor_pkg/world.py": CORRIDOR}
    site = plugin_folder(tmp_path, {"corridor": "corridor_pkg.world:WORLD"}, package)
    probe = "import corridor_pkg, ot_bench.registry as r; print(r.plugin_problems(), r.world('corridor').name)"
    environment = {**os.environ, "PYTHONPATH": str(site)}
    result = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, env=environment)
    assert result.returncode == 0 and result.stdout.split() == ["{}", "corridor"], result.stderr[-2000:]


def test_ot_bench_offers_its_own_worlds_as_entry_points_too():
    from ot_bench import plugins

    offered = plugins.offers(plugins.WORLDS)
    assert {name: offered[name].value for name in ("craft", "football", "stacking")} == {
        "craft": "ot_bench.envs.craft:WORLD", "football": "ot_bench.envs.football:WORLD",
        "stacking": "ot_bench.envs.stacking:WORLD",
    }  # fmt: skip
    assert [w.name for w in registry.worlds()][:3] == ["craft", "football", "stacking"]
    assert all(isinstance(registry.world(name), World) for name in ("craft", "football", "stacking"))
    with pytest.raises(registry.UnknownNameError, match="unknown world 'nope'; valid worlds: craft, football"):
        registry.world("nope")
