"""The static site in a real headless browser (Chromium, driven by Playwright): the page loads with no console
errors and no failed request, its tables and every plot image appear, and its content security policy holds:
no script runs, not even one injected into the page.

Skipped, with the reason, where Playwright or a Chromium is missing: ``pip install playwright`` and a browser,
Debian's (``apt-get install chromium``), Playwright's own (``playwright install chromium``) or the one
``OT_BENCH_CHROMIUM`` names.  ``OT_BENCH_SCREENSHOT=FILE`` keeps a screenshot of the whole page.
"""

import os
import shutil
from pathlib import Path

import pytest

from ot_bench.leaderboard import aggregate, board
from ot_bench.leaderboard import html as site
from ot_bench.testing import learning_record, policy_record

sync_api = pytest.importorskip("playwright.sync_api", reason="Playwright is not installed: pip install playwright")

SHOWN = ("craft", "football")  # an aggregate with methods and plots, and one with none yet


def chromium(playwright) -> str | None:
    """A Chromium to drive: OT_BENCH_CHROMIUM, else Playwright's own, else the system's."""
    if os.environ.get("OT_BENCH_CHROMIUM"):
        return os.environ["OT_BENCH_CHROMIUM"] if Path(os.environ["OT_BENCH_CHROMIUM"]).is_file() else None
    if Path(playwright.chromium.executable_path).exists():
        return playwright.chromium.executable_path
    return next(filter(None, map(shutil.which, ("chromium", "chromium-browser", "google-chrome"))), None)


@pytest.fixture(scope="module")
def browser():
    with sync_api.sync_playwright() as playwright:
        executable = chromium(playwright)
        if executable is None:
            pytest.skip("no Chromium: apt-get install chromium, playwright install chromium, or set OT_BENCH_CHROMIUM")
        browser = playwright.chromium.launch(executable_path=executable, headless=True)
        yield browser
        browser.close()


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """The site of the shipped entries of craft's and football's comparisons with a user's method on craft's
    four tasks (with a hostile name), and those two aggregates."""
    shipped, _ = board.entries()
    tasks = [task for name in SHOWN for task in aggregate.tasks_of(name)]
    hostile = '<img src=x onerror="document.title=1">'
    curves = [[(50_000, 0.4), (300_000, 0.9)]] * 3
    yours = [learning_record(task, hostile, curves, 300_000, board.YOURS) for task in tasks if "craft" in task]
    yours += [policy_record("craft/make-bridge", "<script>document.title=2</script>", [0.5], board.YOURS)]
    found = [record for record in shipped if record["task"] in tasks] + yours
    results = [aggregate.aggregate(found, name) for name in SHOWN]
    index = site.write_site(found, tmp_path_factory.mktemp("site"), results)
    return index, results, tasks


def visit(browser, index: Path):
    """The page loaded in a fresh tab, and what went wrong on the way: console errors, page errors, failed
    requests."""
    page = browser.new_page(viewport={"width": 1400, "height": 900})
    problems = []
    page.on("console", lambda message: message.type == "error" and problems.append(f"console: {message.text}"))
    page.on("pageerror", lambda error: problems.append(f"page error: {error}"))
    page.on("requestfailed", lambda request: problems.append(f"request failed: {request.url}"))
    page.goto(index.as_uri(), wait_until="load")
    return page, problems


def test_the_page_loads_with_its_tables_and_every_plot_and_no_error(browser, built):
    index, results, tasks = built
    page, problems = visit(browser, index)
    assert problems == []
    assert page.title() == "ot-bench leaderboard"
    assert page.locator("table.aggregate").count() == len(results)
    assert page.locator("table.improvement").count() == sum(len(r.aggregated) > 1 for r in results)
    for task in tasks:  # each task's ranking (and the older versions' after it: football's v0 entries)
        assert page.locator(f'section[id="{site._anchor(task)}"] table.ranking').is_visible()
    for table in page.locator("table.aggregate, table.improvement, table.ranking").all():
        assert table.is_visible() and table.locator("tbody tr").count() > 0
    images = page.evaluate("Array.from(document.images, i => [i.getAttribute('src'), i.complete, i.naturalWidth])")
    on_disk = sorted(p.relative_to(index.parent).as_posix() for p in (index.parent / "plots").glob("*.png"))
    assert sorted(src for src, _, _ in images) == on_disk
    assert "plots/aggregate-craft-profiles.png" in on_disk and "plots/aggregate-craft-curves.png" in on_disk
    assert [src for src, complete, width in images if not (complete and width > 0)] == []  # every one drawn
    yours = page.locator("table.aggregate tr.yours").all_inner_texts()  # the hostile names, shown as text
    assert len(yours) == 2 and "onerror=" in yours[0] and "<script>" in yours[1] and "lacks" not in yours[0]
    if os.environ.get("OT_BENCH_SCREENSHOT"):
        page.screenshot(path=os.environ["OT_BENCH_SCREENSHOT"], full_page=True)
    page.close()


def test_no_script_runs_not_even_one_injected_into_the_page(browser, built, tmp_path):
    index, _, _ = built
    page, problems = visit(browser, index)
    assert page.evaluate("document.scripts.length") == 0 and problems == []
    page.close()
    # an injection the escaping missed would still be refused by the content security policy
    shutil.copytree(index.parent, tmp_path / "site")
    injected = tmp_path / "site" / "index.html"
    text = injected.read_text().replace(
        "<body>", '<body><script>document.title = "ran"</script><img src="missing.png" onerror="document.title = 1">'
    )
    injected.write_text(text)
    page, problems = visit(browser, injected)
    assert page.title() == "ot-bench leaderboard"  # neither the script nor the handler ran
    refused = [p for p in problems if "Content Security Policy" in p]
    assert len(refused) == 2, problems
    page.close()
