"""The leaderboard as a static site: ``index.html`` and one reward-curve plot per task under ``plots/``.

The page opens with the ot-bench version and the date it was generated, then
has a section per aggregate asked for (:mod:`ot_bench.leaderboard.aggregate`:
its table of IQM, mean, median and optimality gap over normalized scores, the
probability of improvement between every two methods, the performance profiles
and the IQM sample-efficiency curves, each plot under ``plots/``), then one
section per task with records (by task id): the task and its env id,
the ranked table of :func:`ot_bench.leaderboard.board.table` (each cell the
IQM over seeds with its 95% stratified bootstrap confidence interval, the
user's rows marked "yours"), the task's plot and, per record, a collapsed
details block with its protocol, seeds, runs (commit, hardware, date,
runtime), code link and config.

A plot has one line per learner (learning protocol): the IQM over its runs of
the success rate along environment steps, with a shaded 95% percentile
bootstrap band.  Each run is a step function of its evaluations (0 before the
first, each holding until the next, the last until the end), the convention
of :func:`ot_bench.records.curve_metrics`.  A trained policy (policy
protocol) has no curve: it is a dashed line at its final success IQM (the
scripted expert a ceiling, a random agent a floor).  The task's threshold is
a dotted line.

Records are the user's files as well as the shipped entries: every string
from a record is escaped, only http(s) code URLs become links, and the page
runs no script (its content security policy forbids any).
"""

from __future__ import annotations

import html
import json
import os
import string
from collections.abc import Sequence
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from ot_bench import __version__, stats
from ot_bench.io import atomic_write
from ot_bench.leaderboard import aggregate, board, tables
from ot_bench.records import horizon, step_values
from ot_bench.registry import resolve

PLOTS = "plots"
GRID_POINTS = 100
SAFE = frozenset(string.ascii_letters + string.digits + "-_")

STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 80em; padding: 0 1em; color: #222; }
table { border-collapse: collapse; margin: 1em 0; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: left; }
th { background: #f3f3f3; }
td.number { text-align: right; font-variant-numeric: tabular-nums; white-space: nowrap; }
tr.yours { background: #fff6d6; }
.badge { background: #e0a800; color: #fff; border-radius: 0.3em; padding: 0 0.35em; font-size: 0.8em; }
h2 small { font-weight: normal; color: #666; }
details { margin: 0.4em 0; }
summary { cursor: pointer; }
pre { background: #f6f6f6; padding: 0.6em; overflow-x: auto; }
img { max-width: 100%; }
"""


def plot_task(records: Sequence[dict[str, Any]], task: str, path: str | Path) -> None:
    """The reward-curve plot of ``records`` on ``task``, in the order given (numbered 1, 2, ...), as a PNG file."""
    with atomic_write(path, "wb") as f:
        _plot(task, records, range(1, len(records) + 1), f)


def write_site(
    records: list[dict[str, Any]], folder: str | Path, aggregates: Sequence[aggregate.Aggregate] = ()
) -> Path:
    """Write the leaderboard of ``records`` (tagged with ``source`` as :func:`board.entries` does) into
    ``folder``, creating it: ``index.html``, ``plots/WORLD-TASK.png`` per task and, per aggregate of
    ``aggregates``, its profiles and curves (``plots/aggregate-NAME-profiles.png``, ``-curves.png``) where a
    method is aggregated.  Returns ``index.html``."""
    folder = Path(folder)
    (folder / PLOTS).mkdir(parents=True, exist_ok=True)
    tasks = sorted({record["task"] for record in records})
    plot_names = _plot_names(tasks)
    sections = [_aggregate_section(result, folder) for result in aggregates]
    for task in tasks:
        task_records = [record for record in records if record["task"] == task]
        for version, env_id in enumerate(board.versions(task_records, task)):
            frame = board.table(task_records, task, env_id)
            if version and frame.empty:
                continue
            ranked = list(frame["record"])
            image = f"{PLOTS}/{plot_names[task]}" if not version else f"{PLOTS}/{env_id.rpartition('/')[2]}.png"
            with atomic_write(folder / image, "wb") as f:
                _readable(f)
                _plot(task, ranked, list(frame["rank"]), f)
            sections.append(_section(task, frame, ranked, image, env_id))
    page = _page(tasks, sections, [result.name for result in aggregates])
    index = folder / "index.html"
    with atomic_write(index, "w") as f:
        _readable(f)
        f.write(page)
    return index


def _readable(file: Any) -> None:
    # atomic_write's temporary file is private to its owner (0600); a site is there to be served and read
    if hasattr(os, "fchmod"):  # not on Windows before Python 3.13
        os.fchmod(file.fileno(), 0o644)


# -- the page -------------------------------------------------------------------------------------


def _e(value: Any) -> str:
    return html.escape(str(value), quote=True)


def _page(tasks: Sequence[str], sections: Sequence[str], aggregates: Sequence[str] = ()) -> str:
    contents = "".join(
        f'<li><a href="#{_aggregate_anchor(name)}">across tasks: {_e(_what(name))}</a></li>' for name in aggregates
    ) + "".join(f'<li><a href="#{_anchor(task)}">{_e(task)}</a></li>' for task in tasks)
    body = "\n".join(sections) if sections else "<p>No records.</p>"
    return f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta http-equiv="Content-Security-Policy" content="script-src 'none'; object-src 'none'; base-uri 'none'; \
form-action 'none'">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>ot-bench leaderboard</title>
<style>{STYLE}</style>
</head>
<body>
<header>
<h1>ot-bench leaderboard</h1>
<p>ot-bench {_e(__version__)} &middot; generated {_e(_generated())} &middot; {len(tasks)} task(s).
Cells are the interquartile mean over seeds with its 95% stratified bootstrap confidence interval;
methods rank by the final metric, then by the area under the success curve (AUC); methods level on both share a rank.
A normalized score puts a task's final metric (football's: the goal difference) on one scale: 0 at the random
agent's entry, 1 at the scripted expert's.
Rows marked <span class="badge">yours</span> are your runs.</p>
<ul>{contents}</ul>
</header>
{body}
</body>
</html>
"""


def _generated() -> str:
    # SOURCE_DATE_EPOCH (reproducible builds) pins the date so that a rebuilt site is byte for byte the same
    epoch = os.environ.get("SOURCE_DATE_EPOCH")
    moment = datetime.fromtimestamp(int(epoch), timezone.utc) if epoch else datetime.now(timezone.utc)
    return moment.strftime("%Y-%m-%d %H:%M UTC")


def _section(task: str, frame: pd.DataFrame, ranked: Sequence[dict[str, Any]], image: str, env_id: str) -> str:
    world, name = resolve(task)
    protocol = world.protocol_of(name)
    old = env_id != world.env_id(name)
    key = f"{task} {env_id}" if old else task  # an older version's table has anchors of its own
    # tied methods share a rank, not an id: each row links to its own details block
    links = [_anchor(key, position) for position in range(1, len(frame) + 1)]
    table = tables.html(board.ranking(frame, protocol, links), "ranking")
    alt = f"success rate along environment steps on {task}"
    details = "\n".join(
        _details(key, position, rank, record)
        for position, (rank, record) in enumerate(zip(frame["rank"], ranked, strict=True), start=1)
    )
    marker = f" <small>old version: not comparable with {_e(world.env_id(name))}</small>" if old else ""
    return f"""<section id="{_anchor(key)}">
<h2>{_e(task)} <small>{_e(env_id)}</small>{marker}</h2>
{table}
<figure><img src="{_e(image)}" alt="{_e(alt)}"><figcaption>IQM success rate over seeds with 95% bootstrap band;
dashed: trained policies' final success; dotted: the task's threshold.</figcaption></figure>
<h3>Entries</h3>
{details}
</section>"""


def _what(name: str) -> str:
    return "the whole suite" if name == aggregate.SUITE else name


def _aggregate_anchor(name: str) -> str:
    return f"aggregate-{_slug(name)}"


def _aggregate_section(result: aggregate.Aggregate, folder: Path) -> str:
    """An aggregate's section, its plots written beside the page."""
    notes = "".join(f"<p>{_e(task)}: {_e(why)}</p>" for task, why in result.unscaled.items())
    improvement = ""
    if len(result.aggregated) > 1:
        improvement = (
            "<h3>Probability of improvement</h3>\n<p>P(X &gt; Y): the chance that a run of X (a row) scores above "
            "a run of Y (a column) on a task, ties counted a half, averaged over the tasks.</p>\n"
            + tables.html(aggregate.improvement_table(result), "improvement")
        )
    plots = plot_aggregate(result, folder)
    figures = (
        "\n".join(
            f'<figure><img src="{_e(image)}" alt="{_e(alt)}"><figcaption>{_e(caption)}</figcaption></figure>'
            for image, alt, caption in plots
        )
        or "<p>No method has runs on every task of this aggregate yet: nothing to plot.</p>"
    )
    return f"""<section id="{_aggregate_anchor(result.name)}">
<h2>Across tasks: {_e(_what(result.name))} <small>{len(result.tasks)} tasks</small></h2>
<p>{_e(aggregate.describe(result))}</p>
{tables.html(aggregate.table(result), "aggregate")}
{notes}{improvement}
{figures}
</section>"""


def _details(key: str, position: int, rank: int, record: dict[str, Any]) -> str:
    protocol = record["protocol"]
    settings = ", ".join(f"{_e(key)} {_e(value)}" for key, value in protocol.items() if key != "kind")
    code = record["code"]
    url = code.get("url", "")
    if url.lower().startswith(("http://", "https://")):
        link = f'<a href="{_e(url)}" rel="noopener noreferrer nofollow">{_e(url)}</a>'
    else:
        link = _e(url) if url else "(not given)"
    items = [
        ("method", _e(record["method"])),
        ("source", _e(record.get("source", board.YOURS))),
        ("protocol", f"{_e(protocol['kind'])} ({settings})"),
        ("seeds", ", ".join(_e(run["seed"]) for run in record["runs"])),
        ("code", link + (f" at commit <code>{_e(code['commit'])}</code>" if code.get("commit") else "")),
        ("suite version", _e(record.get("suite_version", ""))),
    ]
    items += [(key, _e(record[key])) for key in ("description", "notes") if record.get(key)]
    listing = "".join(f"<dt>{key}</dt><dd>{value}</dd>" for key, value in items)
    run_rows = "".join(
        "<tr>"
        f'<td class="number">{_e(run["seed"])}</td><td>{_e(run["status"])}</td>'
        f'<td class="number">{board.format_count(run.get("budget"))}</td>'
        f'<td class="number">{_number(run["final"].get("success"))}</td>'
        f'<td class="number">{_number(run["final"].get("return"))}</td>'
        f"<td><code>{_e(run['commit'])}</code></td>"
        f"<td>{_e(_hardware(run['hardware']))}</td><td>{_e(run['date'])}</td>"
        f'<td class="number">{_runtime(run)}</td>'
        "</tr>"
        for run in record["runs"]
    )
    runs = (
        '<table class="runs"><thead><tr><th>seed</th><th>status</th><th>budget</th><th>final success</th>'
        "<th>final return</th><th>commit</th><th>hardware</th><th>date</th><th>runtime (s)</th></tr></thead>"
        f"<tbody>{run_rows}</tbody></table>"
    )
    config = json.dumps(record["config"], indent=2, sort_keys=True)
    return (
        f'<details id="{_anchor(key, position)}"><summary>#{rank} {_e(record["method"])} '
        f"({_e(record.get('source', board.YOURS))}, {_e(protocol['kind'])})</summary>\n"
        f"<dl>{listing}</dl>\n{runs}\n<p>config</p><pre>{_e(config)}</pre>\n</details>"
    )


def _hardware(hardware: Any) -> str:
    if isinstance(hardware, dict):
        return ", ".join(f"{key} {value}" for key, value in sorted(hardware.items(), key=lambda kv: str(kv[0])))
    return str(hardware)


def _runtime(run: dict[str, Any]) -> str:
    covered = run.get("runtime_steps")
    return _number(run["runtime_s"], 1) + (
        f" (its last {board.format_count(covered)} steps)" if covered is not None else ""
    )


def _number(value: Any, digits: int = 2) -> str:
    return "-" if board.missing(value) else f"{value:.{digits}f}"


def _slug(text: str) -> str:
    return "".join(c if c in SAFE else "-" for c in text)


def _anchor(task: str, position: int | None = None) -> str:
    return f"task-{_slug(task)}" + ("" if position is None else f"-{position}")


def _plot_names(tasks: Sequence[str]) -> dict[str, str]:
    """``WORLD-TASK.png`` per task, with only letters, digits, ``-`` and ``_``: no path can leave ``plots/``;
    two ids that come out the same get a number."""
    names: dict[str, str] = {}
    for task in tasks:
        stem = _slug(task.replace("/", "-")) or "task"
        name, n = f"{stem}.png", 1
        while name in names.values():
            n += 1
            name = f"{stem}-{n}.png"
        names[task] = name
    return names


# -- the plot -------------------------------------------------------------------------------------


def _band(axes: Any, x: np.ndarray, runs: Sequence[dict[str, Any]], colour: str, label: str) -> None:
    """The runs' IQM at ``x`` as steps, with its 95% stratified bootstrap band."""
    centre, low, high = stats.stratified_bootstrap_ci([step_values(runs, x)])
    axes.plot(x, centre, color=colour, drawstyle="steps-post", label=label)
    axes.fill_between(x, low, high, color=colour, alpha=0.2, linewidth=0, step="post")


def _label(rank: int, record: dict[str, Any]) -> str:
    # matplotlib reads $...$ as mathematics (a stray one fails the drawing); the rank keeps a name that starts
    # with "_" from being dropped from the legend
    yours = " (yours)" if record.get("source", board.YOURS) == board.YOURS else ""
    return _legend_text(f"{rank}. {record['method']}{yours}")


def _plot(task: str, ranked: Sequence[dict[str, Any]], ranks: Sequence[int], file: Any) -> None:
    world, name = resolve(task)
    horizons = [
        max((horizon(run, r["protocol"]) for run in r["runs"]), default=0) if r["protocol"]["kind"] == "learning" else 0
        for r in ranked
    ]
    end = max(horizons, default=0) or world.protocol_of(name).budget
    grid = np.linspace(0, end, GRID_POINTS)
    figure = Figure(figsize=(8, 4.5), dpi=100)
    axes = figure.add_subplot()
    for position, (rank, record, last) in enumerate(zip(ranks, ranked, horizons, strict=True)):
        colour = f"C{position % 10}"
        if record["protocol"]["kind"] == "learning":
            # the line ends exactly at the record's last step; a run that ended before it (merged records' budgets
            # may differ) keeps its last success, as one that stopped once solved does
            shown = np.append(grid[grid < last], last)
            _band(axes, shown, record["runs"], colour, _label(rank, record))
        else:
            final = [float(run["final"]["success"] or 0.0) for run in record["runs"]]
            axes.axhline(float(stats.iqm(final)), color=colour, linestyle="--", label=_label(rank, record))
    threshold = world.protocol_of(name).threshold
    axes.axhline(threshold, color="0.4", linestyle=":", label=f"threshold {threshold:g}")
    axes.set_xlim(0, end)
    axes.set_ylim(-0.02, 1.02)
    axes.set_xlabel("environment steps")
    axes.set_ylabel("success rate (IQM over seeds)")
    axes.set_title(_legend_text(task))
    _save(axes, figure, file)


def plot_aggregate(result: aggregate.Aggregate, folder: str | Path) -> list[tuple[str, str, str]]:
    """The aggregate's plots, where a method is aggregated: its performance profiles and, where one learns, its
    IQM sample-efficiency curves, as ``folder/plots/aggregate-NAME-{profiles,curves}.png``.  Returns each one's
    path under ``folder``, its alternative text and its caption."""
    if not result.aggregated:
        return []
    stem, what = f"{PLOTS}/{_aggregate_anchor(result.name)}", _what(result.name)
    profiles = (
        "Performance profiles: the fraction of all runs whose normalized score is above tau, with 95% stratified "
        "bootstrap bands."
    )
    plots = [(f"{stem}-profiles.png", _plot_profiles, f"performance profiles of {what}", profiles)]
    if any(method.curve is not None for method in result.aggregated):
        curves = (
            f"IQM sample-efficiency curves: the IQM over all runs of the normalized score along {result.along}, "
            "with 95% stratified bootstrap bands (learners only)."
        )
        plots.append((f"{stem}-curves.png", _plot_curves, f"IQM sample-efficiency curves of {what}", curves))
    (Path(folder) / PLOTS).mkdir(parents=True, exist_ok=True)
    for image, draw, _, _ in plots:
        with atomic_write(Path(folder) / image, "wb") as f:
            _readable(f)
            draw(result, f)
    return [(image, alt, caption) for image, _, alt, caption in plots]


def _legend_text(text: str) -> str:
    return text.replace("$", r"\$")  # matplotlib reads $...$ as mathematics


def _plot_profiles(result: aggregate.Aggregate, file: Any) -> None:
    lines = [(result.taus, *method.profile) for method in result.aggregated]
    axes, figure = _aggregate_plot(result, lines, "performance profiles")
    for tau, what in ((0, "random agent"), (1, "scripted expert")):
        axes.axvline(tau, color="0.4", linestyle=":", linewidth=1)
        axes.annotate(what, (tau, 1.0), fontsize="x-small", color="0.4", rotation=90, ha="right", va="top")
    axes.set_ylim(-0.02, 1.02)
    axes.set_xlabel("normalized score tau")
    axes.set_ylabel("fraction of runs with score > tau")
    _save(axes, figure, file)


def _plot_curves(result: aggregate.Aggregate, file: Any) -> None:
    axes, figure = _aggregate_plot(result, [m.curve for m in result.aggregated], "IQM sample-efficiency curves")
    for level in (0, 1):
        axes.axhline(level, color="0.4", linestyle=":", linewidth=1)
    axes.set_xlabel(result.along)
    axes.set_ylabel("normalized score (IQM over runs)")
    _save(axes, figure, file)


def _aggregate_plot(result: aggregate.Aggregate, lines: Sequence[Any], title: str) -> tuple[Any, Figure]:
    """A figure with one line (x, y, low, high: steps with a band) per aggregated method, a method's colour the
    same in every plot; a method without a line (None) is left out."""
    figure = Figure(figsize=(8, 4.5), dpi=100)
    axes = figure.add_subplot()
    for position, (method, line) in enumerate(zip(result.aggregated, lines, strict=True)):
        if line is None:
            continue
        x, centre, low, high = line
        colour = f"C{position % 10}"
        axes.plot(x, centre, color=colour, drawstyle="steps-post", label=_legend_text(method.label))
        axes.fill_between(x, low, high, color=colour, alpha=0.2, linewidth=0, step="post")
    axes.set_title(f"{title}: {_legend_text(_what(result.name))}")
    return axes, figure


def _save(axes: Any, figure: Figure, file: Any) -> None:
    axes.grid(alpha=0.3)
    axes.legend(loc="best", fontsize="small")
    figure.tight_layout()
    figure.savefig(file, format="png", metadata={"Software": None})


def plot_levels(found: Sequence[dict[str, Any]], task: str, path: str | Path) -> None:
    """One panel per node of ``task``'s hierarchy: each hierarchical learner's success over its last 100
    training episodes at that node (the paper's "average reward"), along the episodes of the whole run, IQM over
    seeds with a 95% bootstrap band; written to ``path`` as a PNG."""
    world, name = resolve(task)
    nodes = [(number, node.task) for number, level in enumerate(world.hierarchy(name).levels, 1) for node in level]
    learners = [record for record in found if any(run.get("levels") for run in record["runs"])]
    figure = Figure(figsize=(3.6 * len(nodes), 3.4), dpi=100)
    panels = figure.subplots(1, len(nodes), squeeze=False)[0]
    for panel, (number, node) in zip(panels, nodes, strict=True):
        for index, record in enumerate(learners):
            runs = [
                {"curve": [
                    {"env_steps": p["episodes"], "success": p["train_success"] or 0.0}
                    for p in run.get("levels", []) if p["task"] == node
                ]}
                for run in record["runs"]
            ]  # fmt: skip
            end = max((run["curve"][-1]["env_steps"] for run in runs if run["curve"]), default=0)
            if not end:
                continue
            grid = np.linspace(0, end, GRID_POINTS)
            _band(panel, grid, runs, f"C{index % 10}", _legend_text(record["method"]))
        panel.set_title(f"level {number}: {node}", fontsize="small")
        panel.set_xlabel("episodes (whole run)")
        panel.set_ylim(-0.02, 1.02)
        panel.grid(alpha=0.3)
    panels[0].set_ylabel("training success (last 100)")
    shown = {}  # a learner may be missing from a panel (no points at that node yet): one legend for all
    for panel in panels:
        shown.update(zip(*reversed(panel.get_legend_handles_labels()), strict=True))
    if shown:
        figure.legend(list(shown.values()), list(shown), loc="upper right", fontsize="small")
    figure.suptitle(task)
    figure.tight_layout()
    with atomic_write(path, "wb") as f:
        figure.savefig(f, format="png", metadata={"Software": None})
