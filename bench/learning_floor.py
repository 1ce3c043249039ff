"""The learning floor: what the gradient steps alone cost per environment step, at the configs' replay ratios.

    python bench/learning_floor.py                  # ours on craft/make-bridge, HAC on stacking/stack-3: ~2 minutes
    python bench/learning_floor.py --learners ours --steps 40000

A learner that takes a gradient step every so many environment steps cannot run faster than those steps
allow, whatever its acting costs.  This trains each learner briefly from its default config (seed 0, so
that its replay memory holds real transitions), then times its update on that memory:

- **ours** (the SMDP DQN of every hierarchical level): for the level with the fullest memory, one learning
  phase (``gradient_steps`` steps on a batch of ``batch_size``, every ``learn_every`` environment steps)
  and its parts: the batch's sample, one forward pass, Adam; then the matrix products of a gradient step
  alone, whose cap no dense float32 learner at that replay ratio can pass here.  It also times the first
  layer's product on a sampled batch, dense (``addmm``) against sparse (``embedding_bag`` over the nonzero
  inputs, the weight gradient by ``index_add_``): Craft's inputs are mostly zeros.
- **hac**: one DDPG step (critic and actor, soft target updates) at the config's batch, and how many
  such steps the config takes per environment step (``gradient_steps`` per level per episode, over the
  run's episodes and steps).

The cap printed is 1 / (learning time per environment step): the most steps/s a whole run could reach
at that replay ratio, on this machine, if acting, the env and the evaluations cost nothing
(``bench/learner_speed.py`` measures whole runs).  Run it on an idle machine: the load average is printed.
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Callable
from functools import partial

import torch
import torch.nn.functional as F

from ot_bench.baselines.flatnet import activations
from ot_bench.learners import learner_class

TASKS = {"ours": "craft/make-bridge", "hac": "stacking/stack-3"}


def timed(call: Callable[[], object], repeats: int) -> float:
    """Microseconds per call, after a warm-up."""
    for _ in range(max(repeats // 10, 10)):
        call()
    start = time.perf_counter()
    for _ in range(repeats):
        call()
    return (time.perf_counter() - start) / repeats * 1e6


def products(layers: list[tuple[torch.Tensor, torch.Tensor]], inputs: torch.Tensor, repeats: int) -> float:
    """Microseconds of the bare matrix products of one DQN gradient step on ``inputs``: three forward passes
    (the online network on the batch and on the next states, the target on the next states), each layer's weight
    gradient and, above the first, its input gradient; none of the elementwise work, sampling or Adam."""
    outputs = activations(layers, inputs)
    total = 0.0
    for i, (weight, bias) in enumerate(layers):
        below, upstream = outputs[i], torch.randn(len(inputs), weight.shape[0])
        total += 3 * timed(partial(torch.addmm, bias, below, weight.T), repeats)
        total += timed(partial(torch.mm, upstream.T, below), repeats)
        if i:
            total += timed(partial(torch.mm, upstream, weight), repeats)
    return total


def smdp_dqn_floor(steps: int, repeats: int) -> None:
    learner = learner_class("ours")(TASKS["ours"], None, 0)
    learner.learn(steps)
    task, agent = max(learner.agents.items(), key=lambda item: item[1].memory.size())
    c = agent.config
    n_inputs = agent.layers[0][0].shape[1]
    print(f"ours on {TASKS['ours']}, level {task!r} after {learner.env_steps:,} steps: {n_inputs} inputs, "
          f"{agent.n_actions} actions, {c.hidden} x 2 hidden, batch {c.batch_size}, "
          f"{c.gradient_steps} gradient step(s) every {c.learn_every} environment steps")  # fmt: skip
    phase = timed(agent.learn, repeats)
    batch = agent._batch(c.batch_size)
    sample = timed(lambda: agent._batch(c.batch_size), repeats)
    forward = timed(lambda: activations(agent.layers, batch[0]), repeats)
    adam = timed(agent.optimizer.step, repeats)
    per_step = phase / c.learn_every
    rest = phase / c.gradient_steps - sample - 3 * forward - adam
    print(f"  one learning phase {phase:,.0f} us: sample {sample:.0f}, one forward pass {forward:.0f} (three a step), "
          f"Adam {adam:.0f}, the backward pass and the rest {rest:.0f}")  # fmt: skip
    print(f"  learning per environment step {per_step:.0f} us: a cap of {1e6 / per_step:,.0f} steps/s")
    bare = products(agent.layers, batch[0], repeats)
    bare_cap = c.learn_every / (c.gradient_steps * bare) * 1e6
    print(
        f"  the matrix products of a gradient step alone (three forward passes, the weight and input gradients) "
        f"{bare:.0f} us: a cap of {bare_cap:,.0f} steps/s for any dense float32 learner at this replay ratio"
    )

    inputs = batch[0].contiguous()
    weight, bias = agent.layers[0]
    table = weight.T.contiguous()
    upstream = torch.randn(len(inputs), weight.shape[0])
    gradient = torch.zeros_like(weight)
    nonzero = (inputs != 0).sum(1).float().mean().item()

    def sparse_forward() -> torch.Tensor:
        rows, columns = inputs.nonzero(as_tuple=True)
        offsets = torch.searchsorted(rows, torch.arange(len(inputs)))
        return F.embedding_bag(columns, table, offsets, mode="sum", per_sample_weights=inputs[rows, columns]) + bias

    def sparse_gradient() -> torch.Tensor:
        rows, columns = inputs.nonzero(as_tuple=True)
        weighted = upstream[rows] * inputs[rows, columns][:, None]
        return torch.zeros(weight.shape[1], weight.shape[0]).index_add_(0, columns, weighted)

    if not torch.allclose(sparse_forward(), torch.addmm(bias, inputs, weight.T), atol=1e-4):
        raise AssertionError("the sparse first layer does not compute the dense one's product")
    dense_f, sparse_f = timed(lambda: torch.addmm(bias, inputs, weight.T), repeats), timed(sparse_forward, repeats)
    dense_g = timed(lambda: torch.mm(upstream.T, inputs, out=gradient), repeats)
    sparse_g = timed(sparse_gradient, repeats)
    print(f"  first layer on a sampled batch ({nonzero:.0f} nonzero inputs of {n_inputs} a row): "
          f"product dense {dense_f:.0f} us, sparse {sparse_f:.0f}; weight gradient dense {dense_g:.0f}, "
          f"sparse {sparse_g:.0f}")  # fmt: skip


def hac_floor(steps: int, repeats: int) -> None:
    learner = learner_class("hac")(TASKS["hac"], None, 0)
    learner.learn(steps)
    c = learner.config
    level = max(learner.levels, key=lambda level: level.memory.size())
    if level.memory.size() < c["batch_size"]:
        raise SystemExit(f"hac: no level holds a batch of {c['batch_size']} after {steps:,} steps: raise --steps")
    step = timed(lambda: level.update(1, c["batch_size"], c["gamma"], c["tau"]), max(repeats // 10, 20))
    per_env_step = c["gradient_steps"] * len(learner.levels) * learner.episodes / learner.env_steps
    per_step = step * per_env_step
    print(f"hac on {TASKS['hac']} after {learner.env_steps:,} steps ({learner.episodes} episodes): "
          f"{c['gradient_steps']} DDPG steps per level per episode, {len(learner.levels)} levels, batch "
          f"{c['batch_size']}, hidden {c['hidden']} x 3")  # fmt: skip
    print(f"  one DDPG step {step:,.0f} us, {per_env_step:.2f} per environment step: learning per environment step "
          f"{per_step:.0f} us, a cap of {1e6 / per_step:,.0f} steps/s")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--learners", nargs="+", choices=sorted(TASKS), default=sorted(TASKS, reverse=True))
    parser.add_argument("--steps", type=int, default=20000, help="training steps before the timing (20000)")
    parser.add_argument("--repeats", type=int, default=2000, help="timed calls per figure (2000)")
    args = parser.parse_args()
    if args.steps < 1 or args.repeats < 1:
        parser.error(f"--steps and --repeats must be at least 1, got {args.steps} and {args.repeats}")
    torch.set_num_threads(1)
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores; torch threads 1")
    for name in args.learners:
        (smdp_dqn_floor if name == "ours" else hac_floor)(args.steps, args.repeats)
    print(f"load average at the end {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
