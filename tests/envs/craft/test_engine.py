"""The Craft rules: data file, generation and transitions of the pure engine."""

import numpy as np
import pytest

from ot_bench.envs.craft.engine import DOWN, EMPTY, LEFT, RIGHT, RULES_FILE, UP, USE, CraftWorld, Rules, generate
from ot_bench.envs.craft.env import RULES


def world_with(cells: dict[tuple[int, int], str], agent: tuple[int, int], facing: int) -> CraftWorld:
    """A world with boundary, the given cells and the agent, nothing else."""
    size = RULES.size
    grid = np.zeros((size, size), dtype=np.uint8)
    grid[0, :] = grid[-1, :] = grid[:, 0] = grid[:, -1] = RULES.kind["boundary"]
    for (row, col), name in cells.items():
        grid[row, col] = RULES.kind[name]
    world = CraftWorld(RULES)
    world.reset(grid.reshape(-1), agent[0] * size + agent[1], facing)
    return world


def held(world: CraftWorld) -> dict[str, int]:
    return {RULES.item_names[i]: int(n) for i, n in enumerate(world.inventory) if n}


def test_max_steps_follow_the_seed_a22():
    seed_values = {"get-wood": 100, "get-iron": 100, "make-stick": 200, "make-bridge": 300, "make-axe": 400}
    seed_values |= {"get-gold": 400, "get-gem": 500}
    for task, steps in seed_values.items():
        assert RULES.task(task).max_steps == steps, task


def test_every_task_of_the_issue_exists_with_its_goal():
    expected = {
        "get-wood": "wood", "get-iron": "iron", "get-grass": "grass", "make-plank": "plank", "make-stick": "stick",
        "make-cloth": "cloth", "make-rope": "rope", "make-bridge": "bridge", "make-bed": "bed", "make-axe": "axe",
        "make-shears": "shears", "get-gold": "gold", "get-gem": "gem",
    }  # fmt: skip
    assert {name: task.goal for name, task in RULES.tasks.items()} == expected


def test_recipes_match_the_original_craft():
    recipes = {
        (RULES.item_names[r.output], RULES.cell_names[r.workshop], tuple(RULES.item_names[i] for i in r.inputs))
        for r in RULES.recipes
    }
    assert recipes == {
        ("plank", "toolshed", ("wood",)), ("rope", "toolshed", ("grass",)), ("axe", "toolshed", ("stick", "iron")),
        ("stick", "workbench", ("wood",)), ("bed", "workbench", ("plank", "grass")),
        ("shears", "workbench", ("stick", "iron")), ("cloth", "factory", ("grass",)),
        ("bridge", "factory", ("wood", "iron")), ("ladder", "factory", ("plank", "stick")),
    }  # fmt: skip


def test_unknown_task_lists_the_valid_ones():
    with pytest.raises(ValueError, match="valid tasks: get-wood, get-iron"):
        RULES.task("make-pizza")


def test_a_malformed_sketch_is_refused(tmp_path):
    original = RULES_FILE.read_text()
    text = original.replace('sketch = ["get-wood", "use toolshed"]', 'sketch = ["use toolshed", "get-wood"]')
    assert text != original
    path = tmp_path / "rules.toml"
    path.write_text(text)
    with pytest.raises(ValueError, match="make-plank"):
        Rules.load(path)


@pytest.mark.parametrize("task", ["get-wood", "get-gold", "get-gem"])
def test_generation_places_every_object_on_free_cells(task):
    spec = RULES.task(task)
    grids, agents, facings = generate(RULES, spec, np.random.default_rng(0).random((500, RULES.draws_per_world)))
    size = RULES.size
    for grid, agent, facing in zip(grids, agents, facings, strict=True):
        square = grid.reshape(size, size)
        assert (square[0] == RULES.kind["boundary"]).all() and (square[:, -1] == RULES.kind["boundary"]).all()
        for name in ("iron", "grass", "wood"):
            assert (grid == RULES.kind[name]).sum() == 4
        for name in ("toolshed", "workbench", "factory"):
            assert (grid == RULES.kind[name]).sum() == 1
        assert grid[agent] == EMPTY and 0 <= facing < 4
        if spec.treasure is None:
            assert not np.isin(grid, [RULES.kind[k] for k in ("gold", "gem", "water", "stone")]).any()
            continue
        rows, cols = np.nonzero(square == RULES.kind[spec.treasure])
        assert rows.tolist() == [1]
        wall = RULES.treasure_walls[spec.treasure]
        around = square[0:3, cols[0] - 1 : cols[0] + 2]
        assert ((around == wall) | (around == RULES.kind["boundary"]) | (around == RULES.kind[spec.treasure])).all()
        assert (around == wall).sum() >= 3


def test_moves_turn_and_move_only_into_free_cells():
    world = world_with({(3, 4): "wood"}, agent=(2, 2), facing=DOWN)
    world.step(RIGHT)
    assert world.row_col == (2, 3) and world.facing == RIGHT
    world.step(UP)
    assert world.row_col == (1, 3) and world.facing == UP
    world.step(UP)  # into the boundary: turns only
    assert world.row_col == (1, 3) and world.facing == UP
    world.step(DOWN)
    world.step(RIGHT)
    assert world.row_col == (2, 4)
    world.step(DOWN)  # wood below: turn only
    assert world.row_col == (2, 4) and world.facing == DOWN
    assert world.step(USE) == (RULES.item["wood"],)
    assert held(world) == {"wood": 1} and world.grid[3, 4] == EMPTY
    assert world.steps == 7


def test_one_use_crafts_every_satisfiable_recipe_of_the_workshop_in_order():
    world = world_with({(2, 3): "toolshed"}, agent=(2, 2), facing=RIGHT)
    for item, count in {"wood": 1, "grass": 1, "stick": 1, "iron": 1}.items():
        world.inventory[RULES.item[item]] = count
    gained = world.step(USE)
    assert [RULES.item_names[i] for i in gained] == ["plank", "rope", "axe"]
    assert held(world) == {"plank": 1, "rope": 1, "axe": 1}


def test_crafting_uses_what_an_earlier_recipe_of_the_same_use_made():
    world = world_with({(2, 3): "workbench"}, agent=(2, 2), facing=RIGHT)
    world.inventory[RULES.item["wood"]] = 1
    world.inventory[RULES.item["iron"]] = 1
    gained = world.step(USE)  # stick from wood, then shears from that stick and the iron
    assert [RULES.item_names[i] for i in gained] == ["stick", "shears"]
    assert held(world) == {"shears": 1}


def test_use_at_a_workshop_without_inputs_does_nothing():
    world = world_with({(2, 3): "factory"}, agent=(2, 2), facing=RIGHT)
    assert world.step(USE) == () and held(world) == {}


def test_a_bridge_removes_water_and_is_used_up():
    world = world_with({(2, 3): "water"}, agent=(2, 2), facing=RIGHT)
    world.step(USE)
    assert world.grid[2, 3] == RULES.kind["water"]  # no bridge: nothing happens
    world.inventory[RULES.item["bridge"]] = 1
    world.step(USE)
    assert world.grid[2, 3] == EMPTY and held(world) == {}


def test_an_axe_breaks_stone_and_is_kept():
    world = world_with({(2, 3): "stone", (2, 4): "stone"}, agent=(2, 2), facing=RIGHT)
    world.inventory[RULES.item["axe"]] = 1
    world.step(USE)
    world.step(RIGHT)
    world.step(USE)
    assert world.grid[2, 3] == EMPTY and world.grid[2, 4] == EMPTY and held(world) == {"axe": 1}


def test_gold_is_picked_up_not_crafted():
    world = world_with({(1, 3): "gold"}, agent=(1, 2), facing=LEFT)
    world.step(RIGHT)
    assert world.step(USE) == (RULES.item["gold"],)


def test_grant_spends_one_step_and_adds_exactly_the_item():
    world = world_with({}, agent=(2, 2), facing=DOWN)
    grid = world.grid.copy()
    assert world.grant(RULES.item["bridge"]) == (RULES.item["bridge"],)
    assert world.grant(None) == ()
    assert held(world) == {"bridge": 1} and world.steps == 2 and (world.grid == grid).all()
