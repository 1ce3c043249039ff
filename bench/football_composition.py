"""Which of football's two levels makes ours' and ovi's composed agents differ: every pairing of their levels.

    python bench/football_composition.py [--runs runs/reproduce/football] [--ovi-runs DIR] [--tasks easy medium hard]
                                         [--games 20]

Ours and the bottom-up baseline (ovi) learn the same two nodes: level 1 ("win the game": attack or defend,
seeing only who owns the ball) and level 2 ("attack": charge, maintain possession or shoot).  For each seed
with a finished or checkpointed ``ours`` and ``ovi`` run under RUNS (``ot-bench reproduce football`` leaves
them there), this plays four composed agents on the same ``--games`` evaluation games, greedy as the
protocol evaluates them: ours' level 1 over ours' attack (ours' own agent), ovi's over ovi's (ovi's own),
and the two crossed.  Where swapping level 1 leaves a score as it was, the two learners differ by their
attacks; where swapping the attack leaves it, they differ by their level 1.

The protocol evaluates on 5 games (``eval_episodes`` in baselines/configs/hierarchical/football.toml);
more games narrow the noise of one figure: a 5-game mean moves by a goal or more between two evaluations
of the same agent.  A run still training is read from its last checkpoint, so the table says each run's
steps.  ``--ovi-runs`` reads ovi's checkpoints from another folder laid out the same way
(``football-TASK/ovi/seedS/checkpoint``): a copy of its checkpoint taken as it passed ours' 2.1M steps, or ovi
trained with ``--budget 2100000``, compares the two at the same budget (a run keeps only its last checkpoint, and
ovi's budget is twice ours).

A second table says what each level learned on, per seed and learner: the primitive steps of its own
transitions and its gradient steps.  Every step of a game is a step of level 1's, but only those under the
attack are the attack's: an attack that learns in the composed game learns on fewer steps than one that
learns on its own env for as long.
"""

from __future__ import annotations

import argparse
import statistics
from pathlib import Path

from ot_bench.evaluation import EVALUATION_SEEDS, PerEpisode, evaluate
from ot_bench.learners import learner_class
from ot_bench.registry import resolve
from ot_bench.stats import bootstrap_difference_ci

PAIRINGS = (("ours", "ours"), ("ovi", "ovi"), ("ours", "ovi"), ("ovi", "ours"))  # (level 1's learner, attack's)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--runs", type=Path, default=Path("runs/reproduce/football"))
    parser.add_argument("--ovi-runs", type=Path, default=None, help="ovi's checkpoints, if not under --runs")
    parser.add_argument("--tasks", nargs="+", choices=["easy", "medium", "hard"], default=["easy", "medium", "hard"])
    parser.add_argument("--games", type=int, default=20, help="evaluation games per agent (the protocol's: 5)")
    args = parser.parse_args()
    if args.games < 1:
        parser.error(f"--games must be at least 1, got {args.games}")
    seeds = EVALUATION_SEEDS[: args.games]
    for task in args.tasks:
        world, _ = resolve(f"football/{task}")
        folder = args.runs / f"football-{task}"
        folders = {"ours": folder, "ovi": (args.ovi_runs or args.runs) / f"football-{task}"}
        print(f"football/{task}: mean goal difference over {args.games} games (greedy); level 1 + attack")
        print(
            f"{'seed':>4}  {'ours steps':>10}  {'ovi steps':>10}  "
            + "  ".join(f"{a} + {b}".rjust(11) for a, b in PAIRINGS)
        )
        totals: dict[tuple[str, str], list[float]] = {pairing: [] for pairing in PAIRINGS}
        learned: list[tuple[str, dict]] = []  # (seed, each learner's [level 1, attack] agents)
        for run in sorted(folder.glob("ours/seed*")):
            seed = run.name.removeprefix("seed")
            checkpoints = {name: folders[name] / name / f"seed{seed}" / "checkpoint" for name in ("ours", "ovi")}
            if not all((path / "state.json").exists() for path in checkpoints.values()):
                continue
            learners = {name: learner_class(name).load(path) for name, path in checkpoints.items()}
            agents = {name: dict(learner.agents) for name, learner in learners.items()}  # before any swap
            scorer = learners["ours"]  # plays every pairing: its agents are swapped in and out
            top, attack = (level[0].task for level in scorer.hierarchy.levels)
            envs = world.make_many(scorer.hierarchy.root, args.games, **scorer.config["env"])
            composed = PerEpisode(lambda episode, env, scorer=scorer: scorer.policy(env))
            scores = []
            for first, second in PAIRINGS:
                scorer.agents = {top: agents[first][top], attack: agents[second][attack]}
                score = evaluate(composed, envs, seeds)
                scores.append(score.mean_return)
                totals[(first, second)].append(score.mean_return)
            scorer.agents = agents["ours"]
            steps = [learners[name].env_steps for name in ("ours", "ovi")]
            print(f"{seed:>4}  {steps[0]:>10,}  {steps[1]:>10,}  " + "  ".join(f"{s:11.2f}" for s in scores))
            learned.append((seed, {name: [agents[name][node] for node in (top, attack)] for name in agents}))
        if not any(totals.values()):
            raise SystemExit(
                f"no seed has both an ours checkpoint under {folders['ours']} and an ovi one under {folders['ovi']} "
                "(LEARNER/seedS/checkpoint)"
            )
        means = [statistics.mean(values) for values in totals.values()]
        print(f"{'mean':>4}  {'':>10}  {'':>10}  " + "  ".join(f"{m:11.2f}" for m in means))
        # Seeds, not games, are the noise that decides a comparison of two learners: resample them.
        difference, low, high = bootstrap_difference_ci(totals[("ours", "ours")], totals[("ovi", "ovi")])
        print(
            f"ours - ovi (their own agents): {difference:+.2f}, 95% bootstrap interval over the seeds "
            f"[{low:+.2f}, {high:+.2f}]"
        )
        # What each level learned on: the primitive steps of its own transitions (a level learns every
        # learn_every of them), and its gradient steps.
        print("what each level learned on: its steps (gradient steps)")
        names = [f"{name} {level}" for name in ("ours", "ovi") for level in ("level 1", "attack")]
        print(f"{'seed':>4}  " + "  ".join(name.rjust(22) for name in names))
        for seed, levels in learned:
            cells = [f"{a.steps:,} ({a.optimizer.steps:,})" for name in ("ours", "ovi") for a in levels[name]]
            print(f"{seed:>4}  " + "  ".join(cell.rjust(22) for cell in cells))
        print()


if __name__ == "__main__":
    main()
