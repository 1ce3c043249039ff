"""The README's user journeys (evaluate your agent; add a result to the leaderboard) run as written."""

import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def journeys() -> list[str]:
    section = ROOT.joinpath("README.md").read_text().split("## Evaluate your agent", 1)[1].split("\n## ", 1)[0]
    return re.findall(r"```bash\n(.*?)```", section, flags=re.DOTALL)


@pytest.mark.parametrize("number", [1, 2])
def test_the_journey_runs_as_written(tmp_path, number):
    shutil.copytree(ROOT / "examples", tmp_path / "examples")
    commands = journeys()[number - 1]
    bin_folder = Path(sys.executable).parent  # the ot-bench console script of this interpreter's environment
    result = subprocess.run(
        ["bash", "-euo", "pipefail", "-c", commands], cwd=tmp_path, capture_output=True, text=True,
        env={"PATH": f"{bin_folder}:/usr/bin:/bin", "OMP_NUM_THREADS": "1", "TQDM_DISABLE": "1"},
    )  # fmt: skip
    assert result.returncode == 0, result.stderr[-3000:]
    assert "<- yours" in result.stdout
    if number == 2:
        assert (tmp_path / "my-entries" / "craft" / "get-wood" / "ours.json").exists()
        assert (tmp_path / "site" / "index.html").exists()
