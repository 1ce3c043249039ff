"""Learning a task's hierarchy level by level with SMDP DQN, top-down or bottom-up.

Top-down (ours, option templates): level 1 first, every lower level still a
template, then each lower level with the templates of the level below it;
template transitions are discounted by ``gamma ** d``.  Bottom-up
(option-value iteration): the lowest level first with primitive actions,
then each higher level over the options already learned below it (composed
by :func:`ot_bench.compose`), discounted by the exact ``gamma ** duration``.
Either way a level is learned once its success on the evaluation seeds (or
over its last training episodes, ``promote_on``) reaches ``promote_at``, or
after ``level_steps`` of its own where the world fixes them; the final agent
is the composition of every level's policy and acts with primitive actions
only, and (``refine``) while it falls short of ``promote_at`` the levels keep
learning in turn.  Each level chooses only among the options whose precondition holds
(``mask_unavailable``: the options framework's initiation sets).  Episodes and
steps are counted over all levels, as the paper's Table 6 does.

Top-down, a level learns where it will be used (``call_starts``): the states in
which its parent called its template, in the parent's own successful training
episodes, start that share of the level's episodes (the rest start from its
env's reset), in worlds that can restart from a state (``snapshot`` and
``reset(options={"state": ...})``).
"""

from __future__ import annotations

import fnmatch
import itertools
from collections.abc import Callable, Iterator, Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from ot_bench.evaluation import PerEpisode, Score, evaluate
from ot_bench.hierarchy import Node
from ot_bench.options import Choice, OptionTemplate
from ot_bench.rollout import Chooser, Episode, Start, Step, rollout
from ot_bench.wrappers import OptionPolicy, OptionTemplateEnvs, OptionTemplateWrapper, compose

from . import checkpoint
from .learner import Callback, Learner
from .smdp_dqn import SMDPDQN, DQNConfig

CURVE_COLUMNS = (
    "env_steps", "episodes", "level", "task", "success", "mean_return", "train_success",
    "composed_success", "composed_return",
)  # fmt: skip

# What promotes a level: the greedy evaluation's success, or the recent training episodes' (the paper's curves).
PROMOTE_ON = ("evaluation", "training")
# How a learned child's transition is discounted when a level refines with its children: by its exact duration at
# the primitive steps' discount (as ovi's), at the world's gamma that the template's gamma ** d uses ("duration"),
# or as the template it replaced (gamma ** d, the expected horizon).
CHILDREN_DISCOUNTS = ("exact", "duration", "template")
# Where the levels keep learning once each is learned (refine): each on its own SMDP in turn, or all at once in the
# composed agent's episodes on the task's env, each level from its own choices there.
REFINE_IN = ("levels", "composed")
# The purpose suffix of a node's SMDPs whose templates gave way to the learned children (refine_with_children).
COMPOSED = "-composed"
# Settings added since checkpoints were first written, at the values that learn as before they were: an older
# checkpoint loads with them.
SETTINGS_SINCE = {"call_starts": 0.0, "call_states": 1, "refine_in": "levels"}
# Between the first training worlds' seeds of one level's parallel envs: keeps them apart from other levels' seeds.
TRAIN_SEED_STRIDE = 1_000_000


class CallStates:
    """The latest ``capacity`` states in which a parent called one level (world snapshots), to start its episodes.

    A ring: a new state replaces the oldest once it is full, so the states follow
    the parent's policy as it learns.  Snapshots are dicts of arrays, kept
    stacked (one array per key), so a checkpoint holds a few arrays.
    """

    def __init__(self, capacity: int) -> None:
        if not isinstance(capacity, int) or capacity < 1:
            raise ValueError(f"call_states must be a whole number of states, at least 1; got {capacity!r}")
        self.capacity = capacity
        self.arrays: dict[str, np.ndarray] = {}
        self.size = self.next = 0

    def add(self, snapshot: dict[str, np.ndarray]) -> None:
        if not self.arrays:
            self.arrays = {k: np.zeros((self.capacity, *np.shape(v)), np.asarray(v).dtype) for k, v in snapshot.items()}
        for key, array in self.arrays.items():
            array[self.next] = snapshot[key]
        self.next = (self.next + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def __len__(self) -> int:
        return self.size

    def sample(self, rng: np.random.Generator) -> dict[str, np.ndarray]:
        """One of the states, uniformly (a copy: the episode may not change the ring)."""
        row = int(rng.integers(self.size))
        return {key: array[row].copy() for key, array in self.arrays.items()}

    def state_dict(self) -> dict[str, Any]:
        return {"arrays": {k: a[: self.size] for k, a in self.arrays.items()}, "size": self.size, "next": self.next}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.size, self.next = state["size"], state["next"]
        self.arrays = {}
        for key, rows in state["arrays"].items():
            self.arrays[key] = np.zeros((self.capacity, *rows.shape[1:]), rows.dtype)
            self.arrays[key][: len(rows)] = rows


class LevelPolicy:
    """A learned level's policy over its node's actions (templates, then primitives), as options ask it.

    It answers many worlds' :class:`~ot_bench.options.Choice` s in one forward
    pass (``choose_many``): each choice with the options that can start in its
    world (where ``masked``), epsilon-greedy with ``epsilon`` (``None``: the
    agent's decayed exploration epsilon) drawing from its own policy's ``rng``.
    Called on an observation alone, it chooses in ``world``.  ``on_choices``, where
    set, sees each batch of choices with the actions chosen.
    """

    def __init__(
        self, agent: SMDPDQN, templates: Sequence[OptionTemplate], masked: bool, epsilon: float | None = 0.0,
        rng: np.random.Generator | None = None, world: Any = None,
        on_choices: Callable[[Sequence[Choice], list[int]], None] | None = None,
    ) -> None:  # fmt: skip
        self.agent, self.templates, self.masked = agent, list(templates), masked
        self.epsilon, self.rng, self.world, self.on_choices = epsilon, rng, world, on_choices
        self.primitives = [True] * (agent.n_actions - len(self.templates))
        self.batch_key = (id(agent), epsilon)  # one network, one exploration setting: one batch

    def mask(self, world: Any) -> np.ndarray | None:
        """Which actions can start in ``world`` (the options framework's initiation sets), where masked."""
        if not self.masked:
            return None
        return np.array([t.precondition(world) for t in self.templates] + self.primitives, dtype=bool)

    def __call__(self, observation: Any) -> int:
        if self.world is None:
            raise TypeError("this level's policy has no world of its own: ask it through a Choice (ot_bench.options)")
        return self.choose_many([Choice(self, observation, self.world)])[0]

    def choose_many(self, choices: Sequence[Choice]) -> list[int]:
        epsilon = self.agent.epsilon if self.epsilon is None else self.epsilon
        observations = [choice.observation for choice in choices]
        masks = [choice.policy.mask(choice.world) for choice in choices]
        actions = self.agent.choose_many(observations, masks, epsilon, [choice.policy.rng for choice in choices])
        if self.on_choices is not None:
            self.on_choices(choices, actions)
        return actions


class ComposedTransitions:
    """Each level's SMDP transitions, read off the composed agent's episodes (``refine_in = "composed"``).

    A level's choice opens a transition in its world.  It closes when the level
    chooses again (its sub-option ended), when a level above it chooses (its own
    option ended: terminated if its task's termination holds, else timed out),
    or when the episode ends.  A level's reward is what its task's env would pay:
    the env's for the root; for a level below, 1 when its termination holds (its
    env's sparse goal reward), or the root's rewards over the transition where its
    node says so (``Node.reward``: football's attack, whose env pays the goals).
    Each transition is discounted as the level's own SMDP would discount it (a
    learned child as ``children_discount`` says).
    """

    def __init__(self, learner: HierarchicalLearner) -> None:
        self.learner, self.hierarchy = learner, learner.hierarchy
        self.depth = {node.task: level for level, nodes in enumerate(self.hierarchy.levels, 1) for node in nodes}
        self.termination = {task: learner.world.template(task).termination for task in self.hierarchy.tasks}
        self.task_of = {id(agent): task for task, agent in learner.agents.items()}
        self.mask = {task: learner._level_policy(task).mask for task in learner.agents}
        # The levels whose reward is the root's over their transitions: the root, and nodes that say so (Node.reward).
        self.paid_by_root = {self.hierarchy.root} | {
            node.task for nodes in self.hierarchy.levels for node in nodes if node.reward == "root"
        }
        self.open: dict[int, dict[str, list[Any]]] = {}  # id(world) -> task -> [observation, action, start, reward]

    def chose(self, choices: Sequence[Choice], actions: list[int]) -> None:
        """A batch of one level's choices (one network's), with the actions chosen."""
        task = self.task_of[id(choices[0].policy.agent)]
        for choice, action in zip(choices, actions, strict=True):
            world, opened = choice.world, self.open.setdefault(id(choice.world), {})
            for deeper in sorted((t for t in opened if self.depth[t] > self.depth[task]), key=self.depth.get)[::-1]:
                self._close(world, deeper, choice.observation, ended=True)
            if task in opened:
                self._close(world, task, choice.observation, ended=False)
            opened[task] = [choice.observation, int(action), world.elapsed_steps, 0.0]

    def stepped(self, step: Step, world: Any) -> None:
        """One step of ``world``'s episode: its reward to the levels the root's pays, and at the episode's end every
        transition closed."""
        opened = self.open.get(id(world), {})
        for task in self.paid_by_root:  # the root, and the few nodes paid as it is: no set built a step
            if task in opened:
                opened[task][3] += step.reward
        if step.episode.over:
            for task in sorted(opened, key=self.depth.get)[::-1]:
                self._close(world, task, step.next_observation, ended=True, terminated=step.terminated)
            self.open.pop(id(world), None)

    def _close(self, world: Any, task: str, observation: Any, ended: bool, terminated: bool = False) -> None:
        start_observation, action, start, reward = self.open[id(world)].pop(task)
        learner, node, agent = self.learner, self.hierarchy.node(task), self.learner.agents[task]
        if task != self.hierarchy.root:
            terminated = bool(self.termination[task](world))
            if task not in self.paid_by_root:
                reward = float(terminated)
        truncated = ended and not terminated
        duration = max(world.elapsed_steps - start, 1)
        primitive = action >= len(node.subtasks)
        info = {"duration": duration, "discount": node.template_gamma}
        discount = learner._discount(node, primitive, info, learner.config["children_discount"])
        mask = None if terminated or truncated else self.mask[task](world)
        agent.observe(
            start_observation, action, reward, observation, terminated, discount, duration, truncated, mask
        )  # fmt: skip
        if ended:
            agent.end_episode(terminated)


class HierarchicalLearner(Learner):
    """The shared machinery of ``ours``, ``ovi`` and ``her``; subclasses set ``name``, ``top_down``, ``hindsight``."""

    name = "hierarchical"
    families = ("hierarchical",)
    top_down = True
    hindsight = False  # relabel goals in each level's memory (goal-conditioned worlds)
    curve_columns = CURVE_COLUMNS

    def __init__(self, task: str, config: dict[str, Any] | None = None, seed: int = 0) -> None:
        super().__init__(task, config, seed)
        if self.config["promote_on"] not in PROMOTE_ON:
            raise ValueError(f"unknown promote_on {self.config['promote_on']!r}; valid: {', '.join(PROMOTE_ON)}")
        if (where := self.config["refine_in"]) not in REFINE_IN:
            raise ValueError(f"unknown refine_in {where!r}; valid: {', '.join(REFINE_IN)}")
        if (children := self.config["children_discount"]) not in CHILDREN_DISCOUNTS:
            raise ValueError(f"unknown children_discount {children!r}; valid: {', '.join(CHILDREN_DISCOUNTS)}")
        for pattern, values in self.config["nodes"].items():
            unknown = sorted(set(values) - set(self.config) - {"nodes", "env"})
            if unknown:
                raise ValueError(f"unknown settings {unknown} in [nodes.{pattern!r}]; valid: {sorted(self.config)}")
        self.hierarchy = self.world.hierarchy(self.root)
        levels = list(enumerate(self.hierarchy.levels, start=1))
        self.order = [(number, node) for number, nodes in (levels if self.top_down else levels[::-1]) for node in nodes]
        self.agents: dict[str, SMDPDQN] = {}
        self.learned: list[str] = []
        self.refining = 0  # the node that learns next once every node is learned (see learn)
        self.final_composed = False  # the last point's composed figures are there only because the budget ended
        n_envs = self.config["n_envs"]
        if self.hindsight and n_envs != 1:  # HER's memory relabels one episode after another
            raise ValueError(f"{self.name} learns on one env at a time (its hindsight memory), got n_envs={n_envs}")
        if not isinstance(n_envs, int) or n_envs < 1:
            raise ValueError(f"n_envs must be a whole number of envs, at least 1; got {n_envs!r}")
        self._envs: dict[str, Sequence[gym.Env]] = {}  # "train/TASK", "eval/TASK" -> that node's SMDPs
        self._root_envs: Sequence[gym.Env] = []  # the raw envs the composed agent is scored on, made once
        # Top-down, where a parent called each level: the states that start its episodes (call_starts).
        self.call_states: dict[str, CallStates] = {}
        for _, node in self.order:
            share = self.node_config(node)["call_starts"]
            if not isinstance(share, (int, float)) or not 0 <= share <= 1:
                raise ValueError(f"call_starts must be a share of episodes from 0 to 1; got {share!r} for {node.task}")
            if self.top_down and share > 0 and node.task != self.hierarchy.root:
                self.call_states[node.task] = CallStates(self.node_config(node)["call_states"])
        self._starts_rng = np.random.default_rng([seed, 1])  # which episodes start from a call state, and which
        self._calls_now: dict[int, list[tuple[str, dict]]] = {}  # a world's calls in its running episode

    def node_config(self, node: Node) -> dict[str, Any]:
        """The settings for learning ``node``: the config file's, then the world's for the node (the paper's
        tables, e.g. football's Table 10), then the ``[nodes."PATTERN"]`` tables that match it in file order,
        then what the user set at the top level, then the user's own ``[nodes."PATTERN"]`` tables (so a run's
        recorded per-node settings, fed back, win over everything)."""
        config = {**self.config, **self.world.node_hyperparameters(node.task)}
        for pattern, values in self.config["nodes"].items():
            if fnmatch.fnmatchcase(node.task, pattern):
                config.update(values)
        config.update({key: value for key, value in self.overrides.items() if key != "nodes"})
        for pattern, values in self.overrides.get("nodes", {}).items():
            if fnmatch.fnmatchcase(node.task, pattern):
                config.update(values)
        return config

    def recorded_config(self) -> dict[str, Any]:
        """The config with, under ``nodes``, each node's effective settings where they differ from the top level's
        (from the world's tables or the file's patterns): fed back as ``--config``, it learns every node alike."""
        nodes = {}
        for _, node in self.order:
            effective = self.node_config(node)
            nodes[node.task] = {
                key: value for key, value in effective.items() if key != "nodes" and value != self.config.get(key)
            }
        return {**self.config, "nodes": {**self.config["nodes"], **nodes}}

    # -- learning ---------------------------------------------------------------------------

    def learn(self, budget: int, callback: Callback | None = None) -> HierarchicalLearner:
        """Learn until the composed agent is solved or ``budget`` environment steps are spent (over all levels).

        The levels are learned in order; once all are, with ``refine``, while the
        composed agent's success is short of ``promote_at``, they keep learning in
        turn, one evaluation interval each (the errors of levels that each pass
        compound).
        """
        if self.final_composed and self.env_steps < budget:  # a larger budget: the old one's end was no end
            self.curve[-1] = {**self.curve[-1], "composed_success": None, "composed_return": None}
            self.final_composed = False
        for index, (level, node) in enumerate(self.order):
            if node.task not in self.learned and self.env_steps < budget:
                self._learn_node(index, level, node, budget, callback)
        refining = self.config["refine"] and len(self.learned) == len(self.order)
        while refining and self.env_steps < budget and not self.solved:
            if self.config["refine_in"] == "composed":
                self._refine_composed(budget, callback)
                continue
            index = self.refining
            self.refining = (index + 1) % len(self.order)
            self._learn_node(index, *self.order[index], budget, callback, refine=True)
        return self

    def _refine_composed(self, budget: int, callback: Callback | None) -> None:
        """The composed agent's episodes on the task's env, ``n_envs`` at once, until the next evaluation: every
        level explores and learns from the transitions of its own choices (:class:`ComposedTransitions`), so each
        learns in the states in which its parent really calls it, and each parent with the children it calls."""
        root = self.hierarchy.node(self.hierarchy.root)
        fresh = f"composed/{root.task}" not in self._envs  # its envs' first episodes seeded (later: their generators)
        envs = self._node_envs(1, root, "composed", self.config["n_envs"])
        transitions = ComposedTransitions(self)
        policies = {
            task: self._level_policy(task, None, agent.rng, on_choices=transitions.chose)
            for task, agent in self.agents.items()
        }
        due = False

        def starts() -> Iterator[int | None]:
            for started in itertools.count():
                if due or self.env_steps >= budget:
                    return
                first = fresh and started < len(envs)
                yield self._level_seed(len(self.order)) + TRAIN_SEED_STRIDE * started if first else None

        def observe(step: Step) -> None:
            transitions.stepped(step, envs[step.episode.env].unwrapped)
            self.env_steps += 1

        def composed(episode: Episode, env: gym.Env) -> OptionPolicy:
            return OptionPolicy(compose(self.task, policies, env), env)

        for _ in rollout(envs, composed, starts(), on_step=observe):
            self.episodes += 1
            due = due or self.env_steps >= self._next_eval
        self._next_eval = (self.env_steps // self.config["eval_every"] + 1) * self.config["eval_every"]
        score = self._composed_score()
        self._record(
            {
                "env_steps": self.env_steps, "episodes": self.episodes, "level": 1, "task": root.task,
                "success": score.success_rate, "mean_return": score.mean_return,
                "train_success": self.agents[root.task].training_success,
                "composed_success": score.success_rate, "composed_return": score.mean_return,
            },
            callback,
        )  # fmt: skip

    @property
    def solved(self) -> bool:
        """The composed agent's last evaluation reached ``promote_at``."""
        last = self.curve[-1]["composed_success"] if self.curve else None
        return last is not None and last >= self.config["promote_at"]

    def _learn_node(
        self, index: int, level: int, node: Node, budget: int, callback: Callback | None, refine: bool = False
    ) -> None:
        """Episodes on the node's SMDP, ``n_envs`` at once, until it is promoted, its ``level_steps`` are spent,
        or the budget is; with ``refine``, until the next evaluation.

        When an evaluation is due (or the budget or the level's steps are spent)
        no new episode starts; the running ones end, then the level is evaluated.
        """
        # Refining top-down with ``refine_with_children``: the level's templates give way to its learned children.
        suffix = COMPOSED if refine and self.top_down and self.config["refine_with_children"] else ""
        envs = self._node_envs(level, node, "train" + suffix, self.config["n_envs"])
        agent = self.agents.get(node.task) or self._new_agent(index, level, node, envs[0])
        self.agents[node.task] = agent
        level_steps = self.node_config(node)["level_steps"]
        explore = self._level_policy(node.task, None, agent.rng)
        due = False

        calls, share = self.call_states.get(node.task), self.node_config(node)["call_starts"]

        def starts() -> Iterator[int | Start | None]:
            """The seed of each episode to start, until an evaluation is due: the agent's first episodes seeded;
            ``call_starts`` of them, once the parent has called the level, from a state in which it did."""
            fresh = agent.episodes == 0
            for started in itertools.count():
                if due or self.env_steps >= budget:
                    return
                seed = self._level_seed(index) + TRAIN_SEED_STRIDE * started if fresh and started < len(envs) else None
                if calls and self._starts_rng.random() < share:
                    yield Start(seed, {"state": calls.sample(self._starts_rng)})
                else:
                    yield seed

        def observe(step: Step) -> None:
            env = envs[step.episode.env]
            # A goal-conditioned world never terminates: reaching the goal ends the episode.
            terminated = step.terminated or bool(step.info.get("is_success"))
            mask = None if terminated or step.truncated else explore.mask(env.unwrapped)
            children = self.config["children_discount"] if suffix else "template"
            discount = self._discount(node, step.action >= env.n_templates, step.info, children)
            agent.observe(
                step.observation, step.action, step.reward, step.next_observation, terminated, discount,
                step.info["duration"], step.truncated, mask,
            )  # fmt: skip
            self.env_steps += step.info["duration"]

        while self.env_steps < budget:
            due = False
            for episode in rollout(envs, lambda episode, env: Chooser(explore, env), starts(), on_step=observe):
                agent.end_episode(episode.success)
                self._episode_called(envs[episode.env].unwrapped, episode.success)
                self.episodes += 1
                spent = level_steps and agent.steps >= level_steps and node.task not in self.learned
                due = due or self.env_steps >= self._next_eval or bool(spent)
            final = self.env_steps >= budget
            if due or final:
                self._next_eval = (self.env_steps // self.config["eval_every"] + 1) * self.config["eval_every"]
                if self._evaluate(level, node, callback, suffix, final) or refine:
                    return

    @property
    def _masked(self) -> bool:
        return bool(self.config["mask_unavailable"])

    def _discount(self, node: Node, primitive: bool, info: dict[str, Any], children: str = "template") -> float:
        """A primitive step: ``primitive_gamma`` (where the config sets one; else the world's gamma).

        A template top-down: the wrapper's ``gamma ** d`` (the paper's A.2.3, the world's gamma).
        A learned option bottom-up: the exact ``primitive_gamma ** duration``; top-down (a learned
        child in its template's place, ``children``): that (``"exact"``), the world's
        ``gamma ** duration`` (``"duration"``: the template's discount with its real length), or
        the template's (``"template"``).  Where a world gives discounts per decision (no horizon:
        stacking, football) both learners discount a decision by the level's ``gamma``, as the
        paper's baselines do.
        """
        gamma = self.config.get("primitive_gamma", node.gamma)
        if primitive:
            return gamma
        if node.horizon is None or (self.top_down and children == "template"):
            return info["discount"]
        if self.top_down and children == "duration":
            return node.gamma ** info["duration"]
        return gamma ** info["duration"]

    def _level_seed(self, index: int) -> int:
        """Seeds a level's agent and its first training world: distinct per level, below EVALUATION_SEEDS."""
        return self.seed * 1_000 + index

    def _new_agent(self, index: int, level: int, node: Node, env: gym.Env) -> SMDPDQN:
        config = self.node_config(node)
        dqn = DQNConfig.from_dict({key: config[key] for key in DQNConfig.__dataclass_fields__})
        view = self.world.level_view(self.root, level)
        hindsight = (env, config["hindsight_arguments"]) if self.hindsight else None
        return SMDPDQN(env.observation_space, env.action_space.n, dqn, self._level_seed(index), view, hindsight)

    def _node_envs(self, level: int, node: Node, purpose: str, count: int) -> Sequence[gym.Env]:
        """``count`` copies of the node's SMDP (``OptionTemplateWrapper``), or for a ``composed`` purpose of the
        task's own env; bottom-up (or for a ``COMPOSED`` purpose), the templates give way to the options learned
        below.  Made at once by the world's ``make_many``: where its envs step together (football's games of one
        batch), so do these (``OptionTemplateEnvs``)."""
        key = f"{purpose}/{node.task}"
        envs = self._envs.get(key, [])
        if len(envs) < count:  # made once per purpose: a second batch would not step with the first
            made = self.world.make_many(node.task, count - len(envs), **self.config["env"])
            if purpose == "composed":  # the task's own env, for the composed agent
                more: Sequence[gym.Env] = made
            elif hasattr(made, "step_many"):
                more = OptionTemplateEnvs(made, lambda env: self._option_env(level, node, purpose, env))
            else:
                more = [self._option_env(level, node, purpose, env) for env in made]
            envs = more if not envs else [*envs, *more]
            self._envs[key] = envs
        return envs if len(envs) == count else list(envs)[:count]

    def _option_env(self, level: int, node: Node, purpose: str, env: gym.Env) -> OptionTemplateWrapper:
        """The node's SMDP over ``env``."""
        option_env = OptionTemplateWrapper(env, self.task, level)
        if not self.top_down or purpose.endswith(COMPOSED):  # fixed controllers (stacking's motions) stay
            policies = self.level_policies(option_env.env)
            for subtask in set(node.subtasks) & set(self.hierarchy.tasks):
                option_env.replace(subtask, compose(self.task, policies, option_env.env, node=subtask))
        if purpose.startswith("train") and set(node.subtasks) & set(self.call_states):
            option_env.on_call = self._called
        return option_env

    def _called(self, subtask: str, world: Any) -> None:
        """A parent's training episode calls ``subtask``: hold the state until the episode ends."""
        if subtask in self.call_states:
            if not hasattr(world, "snapshot"):
                raise TypeError(
                    f"call_starts needs a world that can restart from a state (snapshot() and "
                    f"reset(options={{'state': ...}})); {self.world.name}'s {type(world).__name__} cannot: "
                    "set call_starts = 0"
                )
            self._calls_now.setdefault(id(world), []).append((subtask, world.snapshot()))

    def _episode_called(self, world: Any, success: bool) -> None:
        """A parent's training episode ended: where it succeeded, its calls are where the subtasks are needed
        (the calls of a failed episode, exploring, may be anywhere); keep them to start the subtasks' episodes."""
        calls = self._calls_now.pop(id(world), [])
        for subtask, snapshot in calls if success else ():
            self.call_states[subtask].add(snapshot)

    def _make_env(self, task: str) -> gym.Env:
        """Every level on the task env's default observation, so the levels compose on one env (level views)."""
        return gym.make(self.world.env_id(task), **self.config["env"])

    def _level_policy(
        self, task: str, epsilon: float | None = 0.0, rng: np.random.Generator | None = None, world: Any = None,
        on_choices: Callable[[Sequence[Choice], list[int]], None] | None = None,
    ) -> LevelPolicy:  # fmt: skip
        """A learned node's policy over its actions (templates, then primitives): greedy, or with ``epsilon``
        that often a random allowed action drawn from ``rng``."""
        agent, node = self.agents[task], self.hierarchy.node(task)
        templates = [self.world.template(subtask) for subtask in node.subtasks]
        return LevelPolicy(agent, templates, self._masked, epsilon, rng, world, on_choices)

    def _evaluate(
        self, level: int, node: Node, callback: Callback | None, suffix: str = "", final: bool = False
    ) -> bool:
        """Record a curve point; True when the node is learned: promoted, or its ``level_steps`` spent.
        The level is scored on the SMDP it learns on (``suffix``: with its learned children); the composed
        agent too once every level is learned, or at the budget's end (``final``) once every level has begun
        (the run's final figures: football's last level may still be short of its ``level_steps`` there)."""
        agent = self.agents[node.task]
        envs = self._node_envs(level, node, "eval" + suffix, len(self._eval_seeds))
        epsilon = self.config["eval_epsilon"]

        def evaluated(episode: Episode, env: gym.Env) -> Chooser:
            return Chooser(self._level_policy(node.task, epsilon, self._episode_rng(episode.number)), env)

        score = evaluate(PerEpisode(evaluated), envs, self._eval_seeds)
        settings = self.node_config(node)  # a level may have its own threshold (``[nodes]``)
        level_steps = settings["level_steps"]
        measured = score.success_rate if self.config["promote_on"] == "evaluation" else agent.training_success
        finished = agent.steps >= level_steps if level_steps else measured >= settings["promote_at"]
        if finished and node.task not in self.learned:
            self.learned.append(node.task)
        begun = final and len(self.agents) == len(self.order)
        composed = self._composed_score() if len(self.learned) == len(self.order) or begun else None
        self.final_composed = composed is not None and len(self.learned) < len(self.order)
        point = {
            "env_steps": self.env_steps,
            "episodes": self.episodes,
            "level": level,
            "task": node.task,
            "success": score.success_rate,
            "mean_return": score.mean_return,
            "train_success": agent.training_success,
            "composed_success": None if composed is None else composed.success_rate,
            "composed_return": None if composed is None else composed.mean_return,
        }
        self._record(point, callback)
        return finished

    def _composed_score(self) -> Score:
        """The composed agent on the evaluation seeds, each episode's levels drawing from that episode's generator."""
        # Every episode is reset with an evaluation seed, so the same envs serve every evaluation.
        if not self._root_envs:
            root, n = self.hierarchy.root, len(self._eval_seeds)
            self._root_envs = self.world.make_many(root, n, **self.config["env"])

        def composed(episode: Episode, env: gym.Env) -> OptionPolicy:
            return self.policy(env, rng=self._episode_rng(episode.number))

        return evaluate(PerEpisode(composed), self._root_envs, self._eval_seeds)

    # -- acting ------------------------------------------------------------------------------

    def policy(self, env: gym.Env, rng: np.random.Generator | None = None) -> OptionPolicy:
        """The composed agent acting on ``env`` (the root task's raw env), with ``act`` and ``predict``; with
        ``rng``, every level acts as the protocol evaluates it (epsilon-greedy with ``eval_epsilon``, all levels
        drawing from ``rng``)."""
        return OptionPolicy(compose(self.task, self.level_policies(env, rng), env), env)

    def level_policies(self, env: gym.Env, rng: np.random.Generator | None = None) -> dict[str, LevelPolicy]:
        """Each learned level's policy over its node's actions (templates, then primitives): greedy, or with
        ``rng`` as the protocol evaluates it (see :meth:`policy`)."""
        epsilon = self.config["eval_epsilon"] if rng is not None else 0.0
        return {task: self._level_policy(task, epsilon, rng, env.unwrapped) for task in self.agents}

    # -- checkpoints -------------------------------------------------------------------------

    def state_dict(self) -> dict[str, Any]:
        """The shared state, each level's (:meth:`SMDPDQN.state_dict`) and each training world's generator."""
        return {
            **super().state_dict(),
            "learned": self.learned,
            "refining": self.refining,
            "final_composed": self.final_composed,
            "agents": {task: agent.state_dict() for task, agent in self.agents.items()},
            "call_states": {task: calls.state_dict() for task, calls in self.call_states.items()},
            "starts_rng": checkpoint.generator_state(self._starts_rng),
            "envs": {
                key: [checkpoint.generator_state(env.unwrapped.np_random) for env in envs]
                for key, envs in self._envs.items()
            },
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        super().load_state_dict(state)
        self.learned, self.refining = state["learned"], state["refining"]
        self.final_composed = state.get("final_composed", False)  # absent: a checkpoint from before it
        if "call_states" not in state:  # a checkpoint from before call_starts: it goes on as it learned
            self.call_states = {}
        self.config = {**SETTINGS_SINCE, **self.config}
        for task, calls in state.get("call_states", {}).items():
            self.call_states[task].load_state_dict(calls)
        if "starts_rng" in state:
            checkpoint.set_generator_state(self._starts_rng, state["starts_rng"])
        for index, (level, node) in enumerate(self.order):
            saved = state["agents"].get(node.task)
            if saved is not None:
                env = self._node_envs(level, node, "train", self.config["n_envs"])[0]  # all at once: one batch
                self.agents[node.task] = self._new_agent(index, level, node, env)
                self.agents[node.task].load_state_dict(saved)
        for key, generators in state["envs"].items():
            purpose, task = key.split("/", 1)
            level, node = next((lv, n) for lv, n in self.order if n.task == task)
            for env, generator in zip(self._node_envs(level, node, purpose, len(generators)), generators, strict=True):
                checkpoint.set_generator_state(env.unwrapped.np_random, generator)

    def metrics(self) -> dict[str, Any]:
        """The run's final figures: steps and episodes over all levels, the composed agent's success and return."""
        last = self.curve[-1] if self.curve else {"composed_success": None, "composed_return": None}
        return {
            "env_steps": self.env_steps,
            "episodes": self.episodes,
            "levels_learned": len(self.learned),
            "levels": len(self.order),
            "final_success": last["composed_success"],
            "final_return": last["composed_return"],
            "solved": self.solved,
        }
