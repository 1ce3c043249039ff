"""`ot-bench sweep`: a grid of run directories, finished runs skipped, interrupted or shorter ones resumed."""

import json
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest

from ot_bench.cli import main
from ot_bench.sweep import Cell, grid, run_cell, sweep

FAST = {"eval_every": 1_000, "eval_episodes": 5, "learn_every": 50, "memory_size": 2_000}


@pytest.fixture
def config(tmp_path):
    path = tmp_path / "fast.json"
    path.write_text(json.dumps(FAST))
    return path


def test_the_grid_leaves_out_learners_that_do_not_apply_and_names_its_folders(tmp_path):
    cells, left_out = grid(["craft/get-wood", "stacking/stack-1"], ["ours", "hac"], [0, 1], 1000, tmp_path)
    assert [(c.task, c.learner, c.seed) for c in cells] == [
        ("craft/get-wood", "ours", 0), ("craft/get-wood", "ours", 1),
        ("stacking/stack-1", "ours", 0), ("stacking/stack-1", "ours", 1),
        ("stacking/stack-1", "hac", 0), ("stacking/stack-1", "hac", 1),
    ]  # fmt: skip
    assert cells[1].out == tmp_path / "craft-get-wood" / "ours" / "seed1"
    assert left_out == ["craft/get-wood hac: learner 'hac' does not apply to the craft world; it learns in: stacking"]
    valid = "flat-dqn, hac, her, ippo, mappo, ours, ovi"
    with pytest.raises(ValueError, match=f"unknown learner 'sarsa'; valid learners: {valid}"):
        grid(["craft/get-wood"], ["sarsa"], [0], 1000, tmp_path)
    with pytest.raises(ValueError, match="unknown task 'craft/nope'"):
        grid(["craft/nope"], ["ours"], [0], 1000, tmp_path)


def test_a_finished_run_is_skipped_and_a_larger_budget_resumes_it(tmp_path, config):
    cell = Cell("craft/get-wood", "ours", 0, 1000, tmp_path / "run", config)
    assert cell.state() == "new" and "--resume" not in cell.command()
    assert run_cell(cell).status == "trained"
    assert cell.state() == "done" and run_cell(cell).status == "skipped"
    longer = Cell("craft/get-wood", "ours", 0, 2000, tmp_path / "run", config)
    assert longer.state() == "resume" and "--resume" in longer.command()
    assert run_cell(longer).status == "trained"
    assert json.loads((tmp_path / "run" / "metrics.json").read_text())["env_steps"] >= 2000


def test_an_interrupted_run_resumes_and_its_time_counts_every_segment(tmp_path, config):
    cell = Cell("craft/get-wood", "ours", 0, 1000, tmp_path / "run", config)
    run_cell(cell)
    first = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert first["timed_steps"] == first["env_steps"]
    (tmp_path / "run" / "metrics.json").unlink()  # as if killed before the end
    assert cell.state() == "resume" and run_cell(cell).status == "trained"
    longer = Cell("craft/get-wood", "ours", 0, 2000, tmp_path / "run", config)
    assert run_cell(longer).status == "trained"
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["timed_steps"] == metrics["env_steps"] >= 2000
    assert metrics["wall_clock_s"] >= first["wall_clock_s"]


def test_a_failing_run_is_reported_and_the_sweep_goes_on(tmp_path, config):
    broken = tmp_path / "broken.json"
    broken.write_text(json.dumps({"no_such_setting": 1}))
    cells = [
        Cell("craft/get-wood", "ours", 0, 1000, tmp_path / "bad", broken),
        Cell("craft/get-wood", "ours", 0, 1000, tmp_path / "good", config),
    ]
    results = sweep(cells, jobs=2)
    assert [r.status for r in results] == ["failed", "trained"]
    assert "unknown settings ['no_such_setting']" in results[0].message
    log = tmp_path / "bad" / "error.log"  # all of the error output, not its last line only
    assert results[0].message.endswith(f"(its whole error output: {log})")
    assert "unknown settings ['no_such_setting']" in log.read_text() and not (tmp_path / "good" / "error.log").exists()
    broken.unlink()  # the bad cell, once its config is mended, trains and drops the earlier attempt's log
    assert run_cell(Cell("craft/get-wood", "ours", 0, 1000, tmp_path / "bad", config)).status == "trained"
    assert not log.exists()


def test_the_sweep_command_runs_the_grid_and_says_what_it_left_out(tmp_path, config, capsys):
    argv = ["sweep", "--tasks", "craft/get-wood", "--learners", "ours", "hac", "--seeds", "0", "1"]
    argv += ["--budget", "1000", "--config", str(config), "--out", str(tmp_path)]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "left out: craft/get-wood hac" in out and "2 of 2 runs finished" in out
    assert main(argv) == 0 and out.count(": skipped") == 0 and capsys.readouterr().out.count(": skipped") == 2


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["--tasks", "craft/nope", "--learners", "ours"], "unknown task 'craft/nope'"),
        (["--tasks", "craft/get-wood", "--learners", "sarsa"], "unknown learner 'sarsa'"),
        (["--tasks", "craft/get-wood", "--learners", "ours", "--backend", "slurm"], "invalid choice: 'slurm'"),
        (["--tasks", "craft/get-wood", "--learners", "ours", "--jobs", "0"], "invalid --jobs '0'"),
        (["--learners", "ours"], "the following arguments are required: --tasks"),
    ],
)
def test_bad_input_is_one_line_and_exit_code_2(capsys, argv, expected):
    assert main(["sweep", *argv]) == 2
    err = capsys.readouterr().err
    assert expected in err and len(err.strip().splitlines()) == 1


def test_the_ray_backend_runs_the_same_grid(tmp_path, config):
    pytest.importorskip("ray")  # pip install "ot-bench[ray]"
    cells, _ = grid(["craft/get-wood"], ["ours"], [0, 1], 1000, tmp_path, config)
    results = sweep(cells, backend="ray")
    assert [(r.cell.seed, r.status) for r in results] == [(0, "trained"), (1, "trained")]
    assert [r.status for r in sweep(cells, backend="ray")] == ["skipped", "skipped"]


def _processes_naming(path) -> dict[int, str]:
    """The processes on this machine whose command line names ``path`` (Linux: /proc), by pid."""
    found = {}
    for cmdline in Path("/proc").glob("[0-9]*/cmdline"):
        try:
            text = cmdline.read_bytes().replace(b"\0", b" ").decode()
        except OSError:  # gone meanwhile
            continue
        if str(path) in text:
            found[int(cmdline.parent.name)] = text
    return found


def test_a_terminated_sweep_stops_its_runs_and_leaves_them_to_resume(tmp_path, config):
    argv = ["ot-bench", "sweep", "--tasks", "craft/get-wood", "--learners", "ours", "--seeds", "0", "1"]
    argv += ["--budget", "1000000", "--config", str(config), "--out", str(tmp_path / "runs"), "--jobs", "2"]
    sweep_process = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    curves = [tmp_path / "runs" / "craft-get-wood" / "ours" / f"seed{seed}" / "curve.csv" for seed in (0, 1)]
    try:
        deadline = time.monotonic() + 120
        while not all(curve.exists() for curve in curves) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert all(curve.exists() for curve in curves), "the sweep's runs did not start"
        sweep_process.terminate()
        _, err = sweep_process.communicate(timeout=60)
        assert sweep_process.returncode == 143 and "ot-bench: terminated" in err
        assert _processes_naming(tmp_path / "runs") == {}  # its train processes went with it
    finally:
        for pid in _processes_naming(tmp_path / "runs"):  # a failed test leaves nothing training
            os.kill(pid, signal.SIGKILL)
    for curve in curves:  # each run stopped cleanly: no half-written checkpoint beside it, resumable
        assert not [p.name for p in curve.parent.iterdir() if p.name.startswith(".")]
        assert Cell("craft/get-wood", "ours", 0, 2000, curve.parent, config).state() == "resume"


def test_a_resumed_run_removes_the_checkpoint_a_killed_write_left_half_done(tmp_path, config):
    cell = Cell("craft/get-wood", "ours", 0, 1000, tmp_path / "run", config)
    assert run_cell(cell).status == "trained"
    staging = tmp_path / "run" / ".checkpoint.k1ll3d"  # as atomic_directory names it; SIGKILL leaves it
    staging.mkdir()
    (staging / "tensors.pt").write_bytes(b"half")
    assert run_cell(Cell("craft/get-wood", "ours", 0, 2000, tmp_path / "run", config)).status == "trained"
    assert not staging.exists() and (tmp_path / "run" / "checkpoint" / "tensors.pt").exists()
