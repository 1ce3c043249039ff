"""The ``ot-bench`` command line."""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path

import gymnasium as gym
import numpy as np
from gymnasium.envs.registration import load_env_creator

from . import __version__, records
from .agents import PROTOCOLS
from .data import load_toml
from .io import atomic_write, remove_staging, restore_directory, safe_filename, write_json
from .learners import learner_class, learner_names
from .registry import UnknownNameError, World, make, resolve, worlds
from .regression import TESTS
from .rollout import Episode, Step, rollout
from .runs import RunDirectory
from .sweep import BACKENDS


class UsageError(Exception):
    """Bad input from the command line: printed as one line, exit code 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, no usage dump
        raise UsageError(f"{self.prog}: error: {message}")


def _number(convert: type, accept: Callable[[float], bool], what: str, allowed: str) -> Callable[[str], float]:
    """An argparse type: ``convert(text)`` where ``accept`` holds, else an error naming ``what`` and ``allowed``."""

    def parse(text: str) -> float:
        try:
            value = convert(text)
        except ValueError:
            value = None
        if value is None or not accept(value):  # NaN accepts nothing
            raise argparse.ArgumentTypeError(f"invalid {what} {text!r}: use {allowed}")
        return value

    return parse


_seed = _number(int, lambda v: v >= 0, "seed", "a non-negative integer")
_positive = _number(int, lambda v: v > 0, "budget", "a positive number of environment steps")
_seconds = _number(float, lambda v: v > 0, "time", "a positive number of seconds")
_interval = _number(float, lambda v: v >= 0, "--checkpoint-every", "a number of seconds, 0 or more")
_tolerance = _number(float, lambda v: v >= 0, "tolerance", "a non-negative number")
_jobs = _number(int, lambda v: v > 0, "--jobs", "a positive number of processes")
_threads = _number(int, lambda v: v > 0, "--torch-threads", "a positive number of threads")


def _gif_path(text: str) -> Path:
    path = Path(text)
    if path.suffix.lower() != ".gif":
        raise argparse.ArgumentTypeError(f"invalid --gif path {text!r}: the file name must end in .gif")
    if not path.parent.is_dir():
        raise argparse.ArgumentTypeError(f"invalid --gif path {text!r}: folder {str(path.parent)!r} does not exist")
    return path


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="ot-bench", description="Benchmark environments for hierarchical RL with option templates.")
    parser.add_argument("--version", action="version", version=f"ot-bench {__version__}")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=_Parser)
    known = ", ".join(learner_names())  # their names only: no learner is imported to build the parser

    listing = commands.add_parser("list", help="environments, tasks, hierarchy levels and their templates")
    listing.add_argument("world", nargs="?", help="only this world (e.g. craft)")
    style = listing.add_mutually_exclusive_group()
    style.add_argument("--json", action="store_true", help="print machine-readable JSON")
    style.add_argument("--markdown", action="store_true", help="print a Markdown table (the README's)")

    demo = commands.add_parser("demo", help="run the scripted expert on a task and show the episode")
    demo.add_argument("task", metavar="TASK", help="WORLD/TASK, e.g. craft/get-gold (see `ot-bench list`)")
    demo.add_argument("--seed", type=_seed, default=0, help="world seed (default 0)")
    demo.add_argument("--level", type=int, help="act at this hierarchy level, with its option templates")
    demo.add_argument("--gif", type=_gif_path, metavar="PATH", help="also save the episode as an animated GIF")
    demo.add_argument("--quiet", action="store_true", help="print only the summary line")
    demo.add_argument(
        "--max-steps", type=_positive, metavar="N", help="stop after N primitive steps (football: 300 are 30 s)"
    )

    train = commands.add_parser("train", help="train a learner on a task, into a run directory")
    train.add_argument("task", metavar="TASK", help="WORLD/TASK, e.g. craft/make-bridge")
    train.add_argument("--learner", required=True, help=f"the learner: {known}, or one a package registers")
    train.add_argument("--seed", type=_seed, default=0, help="run seed (default 0)")
    train.add_argument("--budget", type=_positive, default=1_000_000, help="environment steps, all levels (1M)")
    train.add_argument("--out", type=Path, help="run directory (default runs/WORLD-TASK/LEARNER/seedS)")
    train.add_argument(
        "--config", metavar="FILE", help="a TOML or JSON file of hyperparameters overriding the defaults, a run's "
        "config.json (replays its settings, every node's), or the name of a shipped one: ci (the CI reference's)",
    )  # fmt: skip
    train.add_argument("--resume", action="store_true", help="continue the run in --out from its last checkpoint")
    train.add_argument(
        "--checkpoint-every", type=_interval, default=60.0, metavar="S",
        help="checkpoint at the first evaluation S seconds after the last checkpoint (default 60; 0: at every one)",
    )  # fmt: skip
    train.add_argument(
        "--torch-threads", type=_threads, metavar="N",
        help="torch's intra-op threads (default 1, or on --resume the run's own; config.json records it)",
    )  # fmt: skip

    evaluate = commands.add_parser("evaluate", help="score your agent on a task's protocol and see where it ranks")
    evaluate.add_argument("task", metavar="TASK", help="WORLD/TASK, e.g. craft/get-gold")
    evaluate.add_argument(
        "--agent", required=True, metavar="MODULE:FACTORY",
        help="a factory (taking env, seed, task as it likes) returning a policy (act/predict) or a learner (learn): "
        "MODULE:FACTORY (importable) or FILE.py:FACTORY",
    )  # fmt: skip
    evaluate.add_argument("--name", help="the method's name in the record and the tables (default: the factory's)")
    evaluate.add_argument("--protocol", choices=PROTOCOLS, default="auto", help="policy, learning, or by the agent")
    evaluate.add_argument("--seeds", type=_seed, nargs="+", help="run seeds (default: 0 for a policy, 0 1 2 to learn)")
    evaluate.add_argument("--budget", type=_positive, help="learning: environment steps (default: the world's)")
    evaluate.add_argument("--episode-timeout", type=_seconds, metavar="S", help="an episode past S seconds times out")
    evaluate.add_argument("--out", type=Path, help="the record file (default runs/evaluate/WORLD-TASK/NAME.json)")
    evaluate.add_argument("--resume", action="store_true", help="continue the record in --out")
    evaluate.add_argument("--code-url", default="", help="where the agent's code lives, for the record")
    evaluate.add_argument("--code-commit", default="", help="the agent code's commit, for the record")
    evaluate.add_argument("--marl-eval", type=Path, metavar="FILE", help="also write the record as marl-eval JSON")
    evaluate.add_argument("--runs", nargs="+", type=Path, default=[], help="more of your runs to rank beside it")
    evaluate.add_argument(
        "--torch-threads", type=_threads, default=1, metavar="N",
        help="torch's intra-op threads while a learner trains here (the learning protocol; default 1)",
    )  # fmt: skip

    leaderboard = commands.add_parser("leaderboard", help="ranked tables of the entries and your runs")
    leaderboard.add_argument("task", nargs="?", metavar="TASK", help="WORLD/TASK or WORLD (default: all with entries)")
    leaderboard.add_argument(
        "--runs", nargs="+", type=Path, default=[], metavar="PATH",
        help="your records, run directories or folders of them, ranked beside the entries",
    )  # fmt: skip
    leaderboard.add_argument(
        "--aggregate", metavar="NAME", help="across tasks instead: a comparison's tasks (craft, stacking, football, "
        "football-agents) or all (each comparison's, then the whole suite); IQM, optimality gap, probability of "
        "improvement over normalized scores",
    )  # fmt: skip
    leaderboard.add_argument("--html", type=Path, metavar="DIR", help="also write the static page (tables, curves)")

    submit = commands.add_parser("submit", help="validate runs and write their leaderboard entry files")
    submit.add_argument("runs", nargs="+", type=Path, metavar="RUN", help="run directories, records or folders")
    submit.add_argument(
        "--to", type=Path, default=Path("leaderboard-entries"), metavar="DIR",
        help="the entries folder (default ./leaderboard-entries; the project's shipped entries: leaderboard/entries)",
    )  # fmt: skip
    submit.add_argument("--method", help="the method's name in the entry (default: the learner's or agent's)")
    submit.add_argument("--description", default="", help="one paragraph on the method")
    submit.add_argument("--notes", default="", help="how the runs differ from the protocol or the source, and why")

    regress = commands.add_parser("regress", help="compare new runs with reference runs: exit 1 on a regression")
    regress.add_argument("new", nargs="+", metavar="NEW", help="the new runs: records, run directories or folders")
    regress.add_argument(
        "--against", nargs="+", required=True, metavar="REF",
        help="the reference: records, run directories, folders, TASK:METHOD of a leaderboard entry, or "
        "ci:TASK:METHOD of the shipped CI reference",
    )  # fmt: skip
    regress.add_argument("--test", choices=TESTS, default="bootstrap", help="bootstrap CI (default) or welch")
    regress.add_argument("--tolerance", type=_tolerance, default=0.1, help="allowed drop, in the metric's units (0.1)")
    regress.add_argument("--plot", type=Path, metavar="PNG", help="also plot both curves")

    sweep = commands.add_parser("sweep", help="train a grid of tasks x learners x seeds into run directories")
    sweep.add_argument("--tasks", nargs="+", required=True, metavar="TASK", help="WORLD/TASK ids, or WORLD for all")
    sweep.add_argument("--learners", nargs="+", required=True, metavar="LEARNER", help=f"registered learners: {known}")
    sweep.add_argument("--seeds", nargs="+", type=_seed, default=[0, 1, 2, 3, 4], help="run seeds (0 1 2 3 4)")
    sweep.add_argument("--budget", type=_positive, default=1_000_000, help="environment steps per run (1M)")
    sweep.add_argument(
        "--config", metavar="FILE", help="hyperparameters overriding every learner's defaults: a TOML or JSON file, "
        "or the name of a shipped one: ci (the CI reference's)",
    )  # fmt: skip
    sweep.add_argument("--out", type=Path, default=Path("runs"), help="where the run directories go (runs/)")
    sweep.add_argument("--jobs", type=_jobs, help="runs at once here (default: one per core)")
    sweep.add_argument("--torch-threads", type=_threads, default=1, metavar="N", help="torch's threads per run (1)")
    sweep.add_argument("--backend", choices=BACKENDS, default="local", help="local processes, or a Ray cluster")
    sweep.add_argument("--address", help="the Ray cluster's address (ray.init(address=...); default: a local Ray)")

    reproduce = commands.add_parser("reproduce", help="the paper's comparisons: train, submit, the results page")
    reproduce.add_argument(
        "suite", metavar="SUITE",
        help="craft, stacking, football, football-agents (the multi-agent tasks), ci (the CI reference), anchors "
        "(every task's random and scripted entries) or all",
    )  # fmt: skip
    reproduce.add_argument("--out", type=Path, default=Path("runs/reproduce"), help="run directories (runs/reproduce)")
    reproduce.add_argument(
        "--to", type=Path, default=Path("leaderboard/entries"), metavar="DIR",
        help="the entries folder (default leaderboard/entries: the shipped entries, run from a source checkout)",
    )  # fmt: skip
    reproduce.add_argument(
        "--page", type=Path, default=Path("leaderboard"), metavar="DIR",
        help="where the results page (RESULTS.md) and its plots go (default leaderboard/)",
    )  # fmt: skip
    reproduce.add_argument("--no-train", action="store_true", help="only submit finished runs and write the page")
    reproduce.add_argument("--jobs", type=_jobs, help="runs at once here (default: one per core)")
    reproduce.add_argument("--torch-threads", type=_threads, default=1, metavar="N", help="torch's threads per run (1)")
    reproduce.add_argument("--backend", choices=BACKENDS, default="local", help="local processes, or a Ray cluster")
    reproduce.add_argument("--address", help="the Ray cluster's address")
    return parser


def cmd_list(args: argparse.Namespace) -> None:
    chosen = [w for w in worlds() if args.world in (None, w.name)]
    if not chosen:
        raise UnknownNameError(f"unknown world {args.world!r}; valid worlds: {', '.join(w.name for w in worlds())}")
    if args.json:
        print(json.dumps({w.name: {t: _task_record(w, t) for t in w.tasks} for w in chosen}, indent=2))
        return
    if args.markdown:
        print("| Task | Gymnasium id | Max steps | Hierarchy levels: the options each level learns with |")
        print("|---|---|---|---|")
    for world in chosen:
        if not args.markdown:
            print(f"{world.name}: {world.description}")
        for task in world.tasks:
            record = _task_record(world, task)
            levels = [_describe_level(world, nodes) for nodes in record["hierarchy"]["levels"]]
            if args.markdown:
                cells = "<br>".join(f"{n}. {level}" for n, level in enumerate(levels, start=1))
                print(f"| `{world.name}/{task}` | `{record['env_id']}` | {record['max_steps']} | {cells} |")
                continue
            agents = f", {record['agents']} agents ({record['pettingzoo_id']})" if record["agents"] > 1 else ""
            print(f"  {world.name}/{task:<14} {record['env_id']:<34} max steps {record['max_steps']}{agents}")
            for number, level in enumerate(levels, start=1):
                print(f"      level {number}: {level}")


def _describe_level(world: World, nodes: list[dict]) -> str:
    parts = []
    for node in nodes:
        templates = ", ".join(world.template(t).name for t in node["templates"])
        primitives = "primitives" if node["primitives"] else ""
        actions = " + ".join(x for x in (f"{{{templates}}}" if templates else "", primitives) if x)
        parts.append(f"{node['task']} {actions}" + (f" (d={node['horizon']})" if node["horizon"] else ""))
    return "; ".join(parts)


def _task_record(world: World, task: str) -> dict:
    return {
        "env_id": world.env_id(task),
        "max_steps": world.max_steps(task),
        "hierarchy": world.hierarchy(task).to_dict(),
        "protocol": world.protocol_of(task).to_dict(),
        "agents": world.agents_of(task),
        "pettingzoo_id": world.pettingzoo_id_of(task),
    }


def cmd_demo(args: argparse.Namespace) -> int:
    world, task = resolve(args.task)
    entry_point = gym.spec(world.env_id(task)).entry_point  # "module:Class", or the class itself
    creator = entry_point if callable(entry_point) else load_env_creator(entry_point)
    modes = getattr(creator, "metadata", {}).get("render_modes", [])
    render_mode = "rgb_array" if args.gif else ("ansi" if "ansi" in modes else None)
    if world.expert is None:
        raise ValueError(f"the {world.name} world has no scripted expert (World.expert): ot-bench demo plays one")
    env = make(args.task, level=args.level, **({"render_mode": render_mode} if render_mode else {}))
    expert = world.expert(env)
    names = getattr(env, "action_names", None) or getattr(env.unwrapped, "action_names", None)
    where = f" at level {args.level} ({env.node.task})" if args.level else ""
    say = (lambda *a: None) if args.quiet else print
    say(f"{args.task}{where}, seed {args.seed}: the scripted expert plays")
    frames: list = []

    def first_frame(episode: Episode) -> None:
        frames.append(env.render() if render_mode else None)
        if render_mode == "ansi":
            say(frames[0])

    def show(step: Step) -> None:
        frames.append(env.render() if render_mode else None)
        decisions, info, reward = step.episode.decisions, step.info, step.reward
        if names is not None:
            duration = f" ({info['duration']} steps)" if info.get("duration", 1) != 1 else ""
            say(f"  {decisions:4d}  {names[step.action]}{duration}" + (f"  reward {reward:g}" if reward else ""))
        elif decisions % 25 == 0 or info.get("is_success"):
            say(f"  {decisions:4d}  action {np.array2string(np.asarray(step.action), precision=2)}  reward {reward:g}")

    episode = next(rollout([env], lambda episode, env: expert, [args.seed], show, args.max_steps, first_frame))
    if render_mode == "ansi":
        say(frames[-1])
    info = episode.info
    outcome = (
        "solved" if episode.success else "truncated" if episode.truncated else "stopped" if episode.stopped else "ended"
    )
    score = f", score {info['score'][0]}-{info['score'][1]}" if "score" in info else ""
    print(
        f"{outcome} in {episode.steps} primitive steps ({episode.decisions} decisions), return {episode.total:g}{score}"
    )
    if args.gif:
        _save_gif(frames, args.gif, fps=env.metadata.get("render_fps", 8))
        print(f"saved {args.gif}")
    env.close()
    return 0 if episode.success or episode.stopped else 1  # a demo cut short at --max-steps is no failure


def cmd_train(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    world, task = resolve(args.task)
    cls = learner_class(args.learner)
    import torch  # once the learner is known: an unknown name is refused without loading torch

    out = args.out or Path("runs") / f"{world.name}-{task}" / args.learner / f"seed{args.seed}"
    saved = RunDirectory(out).config if args.resume and (out / "config.json").exists() else {}
    threads = _torch_threads(args.torch_threads, saved, out)
    torch.set_num_threads(threads)  # before the learner builds anything
    overrides = _read_config(args.config) if args.config else {}
    if "hyperparameters" in overrides and "learner" in overrides:  # a run's config.json: replay its settings
        if overrides["learner"] != args.learner:
            raise ValueError(
                f"--config {args.config} records a run of {overrides['learner']!r}, not {args.learner!r}: "
                f"replay it with --learner {overrides['learner']}"
            )
        overrides = overrides["hyperparameters"]
    learner = cls(args.task, overrides, args.seed)
    config = {"task": args.task, "learner": args.learner, "seed": args.seed, "torch_threads": threads}
    if saved and "torch_threads" not in saved:  # a run from before config.json kept the count: any continues it
        del config["torch_threads"]
    recorded = learner.recorded_config() if hasattr(learner, "recorded_config") else learner.config  # a user's own
    run = RunDirectory.create(out, {**config, "hyperparameters": recorded}, resume=args.resume)
    kept = {"wall_clock_s": 0.0, "timed_steps": 0}  # the time the checkpoint's steps cost earlier
    if args.resume:
        restore_directory(run.checkpoint)  # a run killed while writing its checkpoint resumes from the one before
        remove_staging(run.checkpoint)  # and the half-written one goes
        if run.checkpoint.exists():
            learner = cls.load(run.checkpoint)
            kept = run.timing()
    bar = tqdm(total=args.budget, initial=min(learner.env_steps, args.budget), unit="step", dynamic_ncols=True)
    started = time.perf_counter()
    steps_before = learner.env_steps

    def save() -> tuple[float, int]:
        run.write_curve(learner.curve, learner.curve_columns)
        learner.save(run.checkpoint)
        timing = (
            kept["wall_clock_s"] + time.perf_counter() - started,
            kept["timed_steps"] + learner.env_steps - steps_before,
        )
        run.write_timing(*timing)
        return timing

    last_checkpoint = [started]

    def on_evaluation(learner: object, point: dict) -> None:
        bar.update(min(point["env_steps"], args.budget) - bar.n)
        shown = ("episodes", "level", "task", "success", "mean_return")
        bar.set_postfix({key: point[key] for key in shown if key in point})
        # A checkpoint holds the replay memories (tens of MB): written at most every --checkpoint-every seconds.
        if time.perf_counter() - last_checkpoint[0] >= args.checkpoint_every:
            save()
            last_checkpoint[0] = time.perf_counter()
        else:
            run.write_curve(learner.curve, learner.curve_columns)

    learner.learn(args.budget, on_evaluation)
    bar.close()
    elapsed, timed_steps = save()
    metrics = {
        **learner.metrics(),
        "budget": args.budget,
        "wall_clock_s": round(elapsed, 1),
        "timed_steps": timed_steps,
    }
    metrics["steps_per_s"] = round(timed_steps / max(elapsed, 1e-9), 1)
    run.write_metrics(metrics)
    levels = f"{metrics['levels_learned']}/{metrics['levels']} levels learned, " if "levels" in metrics else ""
    if metrics["final_success"] is not None:
        final = f"final success {metrics['final_success']}, return {metrics['final_return']}"
    elif learner.curve:  # evaluated, but a hierarchy whose top level has not begun has no composed agent to score
        final = "no composed agent yet (its levels are still learning)"
    else:
        final = "not evaluated (the budget ended before the first evaluation)"
    print(
        f"{args.learner} on {args.task}, seed {args.seed}: {levels}{final}, {learner.env_steps} steps, "
        f"{learner.episodes} episodes, {metrics['steps_per_s']} steps/s -> {out}"
    )
    return 0


def _torch_threads(asked: int | None, saved: dict, out: Path) -> int:
    """torch's intra-op threads for a train run: ``asked``, else the resumed run's (``saved``: its config), else 1.

    A run keeps one count, as it keeps its hyperparameters: its steps per second and, through the order of
    floating-point sums, its curve depend on it.  So a resume asking for another count is refused.
    """
    kept = saved.get("torch_threads")
    if asked is not None and kept is not None and asked != kept:
        raise ValueError(
            f"cannot resume {out}: it trains with --torch-threads {kept}, not {asked}; leave the option out to keep "
            f"its {kept}"
        )
    return asked or kept or 1


def cmd_evaluate(args: argparse.Namespace) -> int:
    from .agents import AgentError, Evaluation, build, load_factory, protocol_of

    world, name = resolve(args.task)
    factory = load_factory(args.agent)
    method = args.name or args.agent.rpartition(":")[2]
    probe = gym.make(world.env_id(name))
    try:  # one agent made to see its shape: the protocol it can take
        agent = build(factory, env=probe, seed=0, task=args.task)
    except Exception as error:  # the user's factory failing is bad input, said in one line
        raise AgentError(f"--agent {args.agent!r}: the factory raised {type(error).__name__}: {error}") from None
    finally:
        probe.close()
    kind = protocol_of(agent, args.protocol)
    if kind == "learning":  # the agent trains in this process: torch on one core unless asked otherwise
        import torch

        torch.set_num_threads(args.torch_threads)
    protocol = world.protocol_of(name) if args.budget is None else replace(world.protocol_of(name), budget=args.budget)
    seeds = args.seeds or ([0] if kind == "policy" else [0, 1, 2])
    out = args.out or Path("runs") / "evaluate" / f"{world.name}-{name}" / f"{safe_filename(method)}.json"
    budget = (
        f", budget {protocol.budget:,} steps, evaluated every {protocol.eval_every:,}" if kind == "learning" else ""
    )
    print(
        f"{method} on {args.task}: the {kind} protocol, {protocol.episodes} evaluation episodes{budget}, seeds {seeds}"
    )
    evaluation = Evaluation(
        args.task, factory, method, out, protocol, kind, {"agent": args.agent},
        code={"url": args.code_url, "commit": args.code_commit}, episode_timeout=args.episode_timeout,
        resume=args.resume, progress=print,
    )  # fmt: skip
    record = evaluation.run(seeds)
    print(f"record: {out}")
    if args.marl_eval:
        write_json(args.marl_eval, records.to_marl_eval([record]))
        print(f"marl-eval JSON: {args.marl_eval}")
    from .leaderboard import board

    others, problems = board.entries(args.runs)
    _report(problems)
    yours = {**record, "source": board.YOURS}
    print(board.format_table(board.table([*others, yours], args.task), world.protocol_of(name)))
    return 0


def cmd_leaderboard(args: argparse.Namespace) -> int:
    from .leaderboard import board

    found, problems = board.entries(args.runs)
    _report(problems)
    if args.aggregate is not None:
        return _aggregate(args, found)
    if args.task is None:
        tasks = sorted({r["task"] for r in found})
    elif "/" in args.task:
        tasks = [args.task]
        resolve(args.task)
    else:
        world = next((w for w in worlds() if w.name == args.task), None)
        if world is None:
            raise UnknownNameError(f"unknown task or world {args.task!r}; valid: {', '.join(w.name for w in worlds())}"
                                   " or a WORLD/TASK id (see `ot-bench list`)")  # fmt: skip
        tasks = [f"{world.name}/{task}" for task in world.tasks]
    for task in tasks:
        world, name = resolve(task)
        protocol = world.protocol_of(name)
        current, *older = board.versions(found, task)
        print(f"{task} ({current}), ranked by final {protocol.metric_name}; "
              "IQM over seeds [95% stratified bootstrap CI]")  # fmt: skip
        print(board.format_table(board.table(found, task), protocol))
        print()
        for env_id in older:  # kept readable until reruns replace them, never ranked with the current game
            print(f"{task} at the OLD VERSION {env_id} (the game has changed since; not comparable with {current})")
            print(board.format_table(board.table(found, task, env_id), protocol))
            print()
    if not tasks:
        print("no entries yet: ot-bench submit RUN_DIR writes one")
    if args.html:
        from .leaderboard.html import write_site

        print(f"wrote {write_site([r for r in found if r['task'] in tasks], args.html)}")
    return 0


def _aggregate(args: argparse.Namespace, found: list) -> int:
    """``ot-bench leaderboard --aggregate NAME``: the aggregates' tables; with ``--html``, the site of their tasks
    with the aggregates' sections."""
    from .leaderboard import aggregate

    if args.task is not None:
        raise UsageError(f"ot-bench leaderboard: error: give TASK or --aggregate, not both (got {args.task!r} and "
                         f"--aggregate {args.aggregate!r})")  # fmt: skip
    results = [aggregate.aggregate(found, name) for name in aggregate.names(args.aggregate)]
    print("\n\n".join(aggregate.text(result) for result in results))
    if args.html:
        from .leaderboard.html import write_site

        tasks = {task for result in results for task in result.tasks}
        print(f"wrote {write_site([r for r in found if r['task'] in tasks], args.html, results)}")
    return 0


def cmd_submit(args: argparse.Namespace) -> int:
    from .leaderboard import board

    found, problems = records.collect(args.runs)
    if problems:
        raise problems[0]  # a malformed run: rejected, nothing written
    if not found:
        raise ValueError(f"no runs in {' '.join(map(str, args.runs))}: give run directories or record files")
    written = board.submit(found, args.to, method=args.method, description=args.description, notes=args.notes)
    for path, record in written:
        print(f"wrote {path}: {records.label(record)}, seeds {[run['seed'] for run in record['runs']]}")
    return 0


def cmd_regress(args: argparse.Namespace) -> int:
    from .regression import compare, one_record

    new, reference = one_record(args.new, "NEW"), one_record(args.against, "--against")
    report = compare(new, reference, test=args.test, tolerance=args.tolerance)
    print(report.text())
    if args.plot:
        from .leaderboard.html import plot_task

        sides = [
            {**reference, "method": f"{reference['method']} (reference)"},
            {**new, "method": f"{new['method']} (new)"},
        ]
        plot_task(sides, new["task"], args.plot)
        print(f"plot: {args.plot}")
    return 1 if report.regressed else 0


def cmd_sweep(args: argparse.Namespace) -> int:
    from .sweep import grid, sweep

    tasks = [task for name in args.tasks for task in _tasks_named(name)]
    from .leaderboard.board import config_file

    config = config_file(args.config) if args.config else None
    cells, left_out = grid(tasks, args.learners, args.seeds, args.budget, args.out, config, args.torch_threads)
    for reason in left_out:
        print(f"left out: {reason}")
    print(f"{len(cells)} runs into {args.out} ({args.backend}); finished ones are skipped, interrupted ones resume")

    results = sweep(cells, jobs=args.jobs, backend=args.backend, address=args.address, on_result=_show_result)
    failed = [r for r in results if r.status == "failed"]
    print(
        f"{len(results) - len(failed)} of {len(results)} runs finished" + (f", {len(failed)} failed" if failed else "")
    )
    return 1 if failed else 0


def cmd_reproduce(args: argparse.Namespace) -> int:
    from .leaderboard import reproduce

    suites = reproduce.suites()
    if args.suite not in (*suites, reproduce.ANCHORS, "all"):
        raise UnknownNameError(f"unknown suite {args.suite!r}; valid: {', '.join(suites)}, {reproduce.ANCHORS}, all")
    failed = 0
    if args.suite in (reproduce.ANCHORS, "all"):  # the floor and the ceiling first: the others are scored on them
        anchors = reproduce.anchors()
        if not args.no_train:
            methods = ", ".join(method for method, _ in anchors.agents)
            print(f"anchors: {methods} on {len(anchors.task_ids)} tasks, into {args.out}")
            reproduce.evaluate_anchors(anchors, args.out, say=lambda line: print(f"  {line}", flush=True))
        made = reproduce.collect_anchors(anchors, args.out)
        for path in reproduce.submit_anchors(made, args.to):
            print(f"wrote {path}")
    for name in suites if args.suite == "all" else (() if args.suite == reproduce.ANCHORS else (args.suite,)):
        suite = suites[name]
        if not args.no_train:
            own = "".join(f", {learner} {budget:,}" for learner, budget in suite.budgets)
            own += "".join(f", {learner} {budget:,} on {task}" for task, learner, budget in suite.task_budgets)
            print(f"{name}: {', '.join(suite.learners)} on {', '.join(suite.task_ids)}, {suite.seeds} seeds, "
                  f"{suite.budget:,} steps each{own}, into {args.out}")  # fmt: skip
            results = reproduce.train(suite, args.out, args.jobs, args.backend, args.address, on_result=_show_result,
                                      torch_threads=args.torch_threads)  # fmt: skip
            failed += sum(r.status == "failed" for r in results)
        written, waiting = reproduce.submit(suite, args.out, args.to)
        for path in written:
            print(f"wrote {path}")
        for reason in waiting:
            print(f"not submitted yet: {reason}")
    found, problems = records.collect([args.to]) if args.to.exists() else ([], [])
    _report(problems)
    print(f"wrote {reproduce.results_page(found, args.page)}")
    return 1 if failed else 0


def _show_result(result: object) -> None:
    print(f"  {result.cell.name}: {result.status}" + (f": {result.message}" if result.message else ""), flush=True)


def _tasks_named(name: str) -> list[str]:
    """``WORLD/TASK`` as itself, ``WORLD`` as every task of the world."""
    world = next((w for w in worlds() if w.name == name), None)
    if world is not None:
        return [f"{world.name}/{task}" for task in world.tasks]
    resolve(name)
    return [name]


def _unrecognized(parser: argparse.ArgumentParser, command: str, unknown: list[str]) -> str:
    """What argparse says of unknown arguments, with the options the command does take."""
    subcommands = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    options = sorted({o for a in subcommands.choices[command]._actions for o in a.option_strings if o.startswith("--")})
    return (
        f"ot-bench {command}: error: unrecognized arguments: {' '.join(unknown)}; valid options: {', '.join(options)}"
    )


def _report(problems: list) -> None:
    for problem in problems:
        print(f"ot-bench: skipped {problem}", file=sys.stderr)


def _read_config(value: str) -> dict:
    from .leaderboard.board import config_file

    path = config_file(value)
    try:
        return load_toml(path) if path.suffix == ".toml" else json.loads(path.read_text())
    except (OSError, ValueError) as error:
        raise ValueError(f"cannot read --config {str(path)!r}: {error}") from None


def _save_gif(frames: list[np.ndarray], path: Path, fps: int) -> None:
    from PIL import Image

    images = [Image.fromarray(frame) for frame in frames]
    with atomic_write(path) as f:
        images[0].save(f, format="GIF", save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)


TERMINATED = 128 + signal.SIGTERM  # the exit code of a program SIGTERM stopped, as the shell reports it


class Terminated(SystemExit):
    """SIGTERM, raised where the program is, so that what it was writing is cleaned up as after Ctrl-C (a half-written
    checkpoint removed, a sweep's runs stopped) instead of the process vanishing mid-write."""

    def __init__(self) -> None:
        super().__init__(TERMINATED)


def _raise_terminated(signum: int, frame: object) -> None:
    raise Terminated


def main(argv: Sequence[str] | None = None) -> int:
    if threading.current_thread() is not threading.main_thread():  # signal handlers belong to the main thread
        return _main(argv)
    previous = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        return _main(argv)
    except Terminated:
        print("ot-bench: terminated; an unfinished run resumes from its last checkpoint (train: --resume; sweep "
              "and reproduce: the same command again)", file=sys.stderr)  # fmt: skip
        return TERMINATED
    finally:
        signal.signal(signal.SIGTERM, previous)


def _main(argv: Sequence[str] | None) -> int:
    parser = build_parser()
    try:
        args, unknown = parser.parse_known_args(argv)
        if unknown:
            raise UsageError(_unrecognized(parser, args.command, unknown))
        if args.command == "list":
            cmd_list(args)
            return 0
        commands = {
            "demo": cmd_demo, "train": cmd_train, "evaluate": cmd_evaluate, "leaderboard": cmd_leaderboard,
            "submit": cmd_submit, "regress": cmd_regress, "sweep": cmd_sweep, "reproduce": cmd_reproduce,
        }  # fmt: skip
        return commands[args.command](args)
    except UsageError as error:
        print(error, file=sys.stderr)
        return 2
    except (ValueError, FileExistsError, FileNotFoundError) as error:  # found past parsing: unknown task, ...
        print(f"ot-bench: error: {error}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # output piped into `head` and the like
        sys.stderr.close()
        return 0


if __name__ == "__main__":
    sys.exit(main())
