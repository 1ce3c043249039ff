"""The ``ot-bench`` command line."""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import gymnasium as gym
import numpy as np
from gymnasium.envs.registration import load_env_creator

from . import __version__
from .data import load_toml
from .io import atomic_write
from .registry import UnknownNameError, World, make, resolve, worlds
from .runs import RunDirectory


class UsageError(Exception):
    """Bad input from the command line: printed as one line, exit code 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, no usage dump
        raise UsageError(f"{self.prog}: error: {message}")


def _seed(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = -1
    if value < 0:
        raise argparse.ArgumentTypeError(f"invalid seed {text!r}: use a non-negative integer")
    return value


def _positive(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value <= 0:
        raise argparse.ArgumentTypeError(f"invalid budget {text!r}: use a positive number of environment steps")
    return value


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

    train = commands.add_parser("train", help="train a reference learner on a task, into a run directory")
    train.add_argument("task", metavar="TASK", help="WORLD/TASK, e.g. craft/make-bridge")
    train.add_argument(
        "--learner", required=True,
        help="ours (option templates, top-down), ovi (bottom-up), flat-dqn, hac (stacking) or her (stacking)",
    )  # fmt: skip
    train.add_argument("--seed", type=_seed, default=0, help="run seed (default 0)")
    train.add_argument("--budget", type=_positive, default=1_000_000, help="environment steps, all levels (1M)")
    train.add_argument("--out", type=Path, help="run directory (default runs/WORLD-TASK/LEARNER/seedS)")
    train.add_argument("--config", type=Path, help="a TOML or JSON file of hyperparameters overriding the defaults")
    train.add_argument("--resume", action="store_true", help="continue the run in --out from its last checkpoint")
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
            print(f"  {world.name}/{task:<14} {record['env_id']:<34} max steps {record['max_steps']}")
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
    }


def cmd_demo(args: argparse.Namespace) -> int:
    world, task = resolve(args.task)
    modes = load_env_creator(gym.spec(world.env_id(task)).entry_point).metadata.get("render_modes", [])
    render_mode = "rgb_array" if args.gif else ("ansi" if "ansi" in modes else None)
    env = make(args.task, level=args.level, render_mode=render_mode)
    expert = world.expert(env)
    names = getattr(env, "action_names", None) or getattr(env.unwrapped, "action_names", None)
    observation, _ = env.reset(seed=args.seed)
    where = f" at level {args.level} ({env.node.task})" if args.level else ""
    say = (lambda *a: None) if args.quiet else print
    say(f"{args.task}{where}, seed {args.seed}: the scripted expert plays")
    frames = [env.render()]
    if render_mode == "ansi":
        say(frames[0])
    total, steps, info = 0.0, 0, {}
    terminated = truncated = False
    # Goal-conditioned worlds never terminate: the demo stops at the first success.
    while not (terminated or truncated or info.get("is_success")):
        action = expert.act(observation)
        observation, reward, terminated, truncated, info = env.step(action)
        total += reward
        steps += 1
        frames.append(env.render())
        if names is not None:
            duration = f" ({info['duration']} steps)" if info.get("duration", 1) != 1 else ""
            say(f"  {steps:4d}  {names[action]}{duration}" + (f"  reward {reward:g}" if reward else ""))
        elif steps % 25 == 0 or info.get("is_success"):
            say(f"  {steps:4d}  action {np.array2string(np.asarray(action), precision=2)}  reward {reward:g}")
    if render_mode == "ansi":
        say(frames[-1])
    outcome = "solved" if info.get("is_success") else ("truncated" if truncated else "ended")
    score = f", score {info['score'][0]}-{info['score'][1]}" if "score" in info else ""
    print(f"{outcome} in {env.unwrapped.elapsed_steps} primitive steps ({steps} decisions), return {total:g}{score}")
    if args.gif:
        _save_gif(frames, args.gif, fps=env.metadata.get("render_fps", 8))
        print(f"saved {args.gif}")
    env.close()
    return 0 if info.get("is_success") else 1


def cmd_train(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from .baselines import LEARNERS, make_learner

    world, task = resolve(args.task)
    overrides = _read_config(args.config) if args.config else {}
    learner = make_learner(args.learner, args.task, overrides, args.seed)
    out = args.out or Path("runs") / f"{world.name}-{task}" / args.learner / f"seed{args.seed}"
    config = {"task": args.task, "learner": args.learner, "seed": args.seed, "hyperparameters": learner.config}
    run = RunDirectory.create(out, config, resume=args.resume)
    if args.resume and run.checkpoint.exists():
        learner = LEARNERS[args.learner].load(run.checkpoint)
    bar = tqdm(total=args.budget, initial=min(learner.env_steps, args.budget), unit="step", dynamic_ncols=True)

    def on_evaluation(learner: object, point: dict) -> None:
        bar.update(min(point["env_steps"], args.budget) - bar.n)
        shown = ("episodes", "level", "task", "success", "mean_return")
        bar.set_postfix({key: point[key] for key in shown if key in point})
        run.write_curve(learner.curve, learner.curve_columns)
        learner.save(run.checkpoint)

    started = time.perf_counter()
    steps_before = learner.env_steps
    learner.learn(args.budget, on_evaluation)
    bar.close()
    elapsed = time.perf_counter() - started
    learner.save(run.checkpoint)
    run.write_curve(learner.curve, learner.curve_columns)
    metrics = {**learner.metrics(), "budget": args.budget, "wall_clock_s": round(elapsed, 1)}
    metrics["steps_per_s"] = round((learner.env_steps - steps_before) / max(elapsed, 1e-9), 1)
    run.write_metrics(metrics)
    levels = f"{metrics['levels_learned']}/{metrics['levels']} levels learned, " if "levels" in metrics else ""
    print(
        f"{args.learner} on {args.task}, seed {args.seed}: {levels}final success {metrics['final_success']}, "
        f"return {metrics['final_return']}, {learner.env_steps} steps, {learner.episodes} episodes, "
        f"{metrics['steps_per_s']} steps/s -> {out}"
    )
    return 0


def _read_config(path: Path) -> dict:
    try:
        return load_toml(path) if path.suffix == ".toml" else json.loads(path.read_text())
    except (OSError, ValueError) as error:
        raise ValueError(f"cannot read --config {str(path)!r}: {error}") from None


def _save_gif(frames: list[np.ndarray], path: Path, fps: int) -> None:
    from PIL import Image

    images = [Image.fromarray(frame) for frame in frames]
    with atomic_write(path) as f:
        images[0].save(f, format="GIF", save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if args.command == "list":
            cmd_list(args)
            return 0
        return cmd_demo(args) if args.command == "demo" else cmd_train(args)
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
