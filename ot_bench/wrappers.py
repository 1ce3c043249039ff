"""The option-template SMDP of one hierarchy level, and composition of learned levels into one agent."""

from __future__ import annotations

from collections.abc import Callable, Generator, Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .hierarchy import Hierarchy, Node
from .options import Choice, Grant, LearnedOption, Option, OptionResult, Policy, Primitive, decide, drive, option_steps
from .registry import resolve
from .validation import discrete_action


def primitive_options(env: gym.Env) -> list[Primitive]:
    """The primitive actions of a ``Discrete`` env as options, named by the world's ``action_names`` if it has them."""
    space = env.action_space
    if not isinstance(space, spaces.Discrete):
        raise TypeError(f"option templates need a Discrete primitive action space, got {space}")
    names = getattr(env.unwrapped, "action_names", None) or [str(a) for a in range(space.n)]
    return [Primitive(int(space.start) + a, names[a]) for a in range(space.n)]


class OptionTemplateWrapper(gym.Wrapper):
    """The SMDP of one level of a task's hierarchy, over a world env of that level's task.

    ``env`` is the env of a task at ``level`` of the hierarchy of ``task``
    (``"craft/get-gold"``, level 2 -> a ``craft/make-bridge`` env).  Actions are
    ``Discrete(templates + primitives)``: first the level's option templates in
    the hierarchy's order, then the primitive actions (when the level allows
    them).  One step runs the chosen option to its end (termination, timeout,
    or the episode's end) and returns the observation at that moment, the
    undiscounted sum of the rewards of its primitive steps, and in ``info``:

    * ``duration``: primitive steps taken; ``option``: the option's name;
    * ``discount``: what a learner discounts this transition by, ``gamma`` for a
      primitive and ``gamma ** d`` for a template (the paper's A.2.3);
    * ``precondition_failed``: True when the chosen template could not start;
      the step was then one step of doing nothing (the world unchanged, one
      step of the episode's budget spent, reward as the world gives it).

    :meth:`replace` puts a learned option in a template's place.  ``on_call``,
    where set, sees ``(subtask, world)`` each time a subtask's option is about
    to start (its precondition holds): the states in which this level calls
    its children.
    """

    def __init__(self, env: gym.Env, task: str, level: int) -> None:
        super().__init__(env)
        self._world = env.unwrapped  # asked for at every step: gymnasium's property walks the wrapper chain
        self.world_spec, root = resolve(task)
        self.hierarchy: Hierarchy = self.world_spec.hierarchy(root)
        own_task = getattr(self._world, "task_name", None)
        nodes = self.hierarchy.level(level)
        matches = [node for node in nodes if node.task == own_task]
        if not matches:
            raise ValueError(
                f"level {level} of {task} learns {', '.join(n.task for n in nodes)}, but env is a {own_task!r} env"
            )
        self.level = level
        self.node: Node = matches[0]
        self.options: list[Option] = [self.world_spec.template(subtask) for subtask in self.node.subtasks]
        self.n_templates = len(self.options)
        if self.node.primitives:
            self.options += primitive_options(env)
        self.action_space = spaces.Discrete(len(self.options))
        self.on_call: Callable[[str, Any], None] | None = None
        self._observation = None

    @property
    def unwrapped(self) -> gym.Env:
        return self._world

    @property
    def action_names(self) -> tuple[str, ...]:
        return tuple(option.name for option in self.options)

    def action_mask(self) -> np.ndarray:
        """Which actions can start now: each option's precondition on the world (primitives always can)."""
        world = self._world
        return np.array([option.precondition(world) for option in self.options], dtype=bool)

    def replace(self, subtask: str, option: Option) -> None:
        """Use ``option`` (typically a :class:`LearnedOption`) where the template for ``subtask`` stood."""
        if subtask not in self.node.subtasks:
            raise ValueError(
                f"{self.node.task} has no template for {subtask!r}; its templates stand for {self.node.subtasks}"
            )
        self.options[self.node.subtasks.index(subtask)] = option

    def reset(self, **kwargs: Any) -> tuple[Any, dict]:
        self._observation, info = self.env.reset(**kwargs)
        return self._observation, info

    def step(self, action: int) -> tuple[Any, float, bool, bool, dict]:
        index, steps = self.begin(action)
        return self.end(index, drive(steps, self.env))

    def begin(self, action: Any) -> tuple[int, Generator[Any, Any, OptionResult]]:
        """The first half of :meth:`step`: the chosen option's index and its execution (:func:`option_steps`), for
        a driver to run; :meth:`end` turns its result into the step's five-tuple."""
        if type(action) is int and 0 <= action < len(self.options):  # the learners' choices: no checks to make
            index = action
        else:
            index = discrete_action(action, self.action_space, self.action_names)
        if self._observation is None:
            raise RuntimeError("call reset() before step()")
        is_template = index < self.n_templates
        if is_template and self.on_call is not None and self.options[index].precondition(self._world):
            self.on_call(self.node.subtasks[index], self._world)
        return index, option_steps(self.options[index], self._world, self._observation)

    def end(self, index: int, result: OptionResult) -> tuple[Any, float, bool, bool, dict]:
        """The step's five-tuple once option ``index`` has run (see :meth:`begin`)."""
        discount = self.node.template_gamma if index < self.n_templates else self.node.gamma
        info = {**result.info, "duration": result.duration, "option": self.options[index].name, "discount": discount}
        self._observation = None if result.terminated or result.truncated else result.observation
        return result.observation, result.reward, result.terminated, result.truncated, info


class OptionTemplateEnvs(Sequence[OptionTemplateWrapper]):
    """Option-template SMDPs over ``envs`` that step together (a world's :meth:`~ot_bench.registry.World.make_many`
    with a ``step_many``, as football's games of one batch).

    :func:`~ot_bench.rollout.rollout` plays them one primitive step a round:
    :meth:`start` begins the chosen options, each :meth:`advance` answers the
    choices they ask together and takes one step of every running option in
    one call of the envs' ``step_many``, and returns the steps of the options
    that ended.  So an env whose option ends chooses its next one while the
    others' options run on.  Each env's step is the one it takes alone.
    """

    def __init__(self, envs: Sequence[gym.Env], wrap: Callable[[gym.Env], OptionTemplateWrapper]) -> None:
        if not hasattr(envs, "step_many"):
            raise TypeError(f"OptionTemplateEnvs needs envs that step together (a step_many), got {type(envs)}")
        self.base = envs
        self.envs = [wrap(env) for env in envs]
        self._running: dict[int, tuple[int, Generator[Any, Any, OptionResult]]] = {}  # env -> (option, execution)
        self._pending: dict[int, Any] = {}  # env -> its option's next command
        self._ended: dict[int, tuple[Any, float, bool, bool, dict]] = {}

    def __len__(self) -> int:
        return len(self.envs)

    def __getitem__(self, index: int) -> OptionTemplateWrapper:  # type: ignore[override]
        return self.envs[index]

    def start(self, indices: Sequence[int], actions: Sequence[Any]) -> None:
        """Begin ``envs[i].step(a)`` for each ``i``, ``a`` of ``indices``, ``actions``."""
        for i, action in zip(indices, actions, strict=True):
            if i in self._running:
                raise RuntimeError(f"env {i}'s option is still running: advance() until it ends")
            self._running[i] = self.envs[i].begin(action)
            self._send(i, None)

    def advance(self) -> list[tuple[int, tuple[Any, float, bool, bool, dict]]]:
        """One primitive step of every running option (their choices answered first, in one batch); each env
        whose option ended, with its step's five-tuple, in env order."""
        while asked := [i for i in sorted(self._pending) if isinstance(self._pending[i], Choice)]:
            for i, answer in zip(asked, decide([self._pending[i] for i in asked]), strict=True):
                self._send(i, answer)
        stepping = sorted(self._pending)
        primitive = [i for i in stepping if not isinstance(self._pending[i], Grant)]
        for i in stepping:
            if isinstance(self._pending[i], Grant):
                self._send(i, self.base[i].unwrapped.instant_step(self._pending[i].outcome))
        if primitive:
            outcomes = self.base.step_many(primitive, [self._pending[i] for i in primitive])
            for i, outcome in zip(primitive, outcomes, strict=True):
                self._send(i, outcome)
        ended, self._ended = sorted(self._ended.items()), {}
        return ended

    def step_many(self, indices: Sequence[int], actions: Sequence[Any]) -> list[tuple[Any, float, bool, bool, dict]]:
        """``envs[i].step(a)`` for each ``i``, ``a`` of ``indices``, ``actions``: every option run to its end."""
        self.start(indices, actions)
        ended: dict[int, tuple[Any, float, bool, bool, dict]] = {}
        while len(ended) < len(indices):
            ended.update(self.advance())
        return [ended[i] for i in indices]

    def _send(self, i: int, reply: Any) -> None:
        option, steps = self._running[i]
        try:
            self._pending[i] = steps.send(reply)  # a generator's first send must be None: next()
        except StopIteration as result:
            del self._pending[i], self._running[i]
            self._ended[i] = self.envs[i].end(option, result.value)

    def close(self) -> None:
        for env in self.envs:
            env.close()


def compose(task: str, policies: Mapping[str, Policy], env: gym.Env, node: str | None = None) -> LearnedOption:
    """The agent for ``task`` built from learned level policies, each in the place of its template.

    ``policies`` maps each task of the hierarchy to a policy over that node's
    actions (its templates, then the primitives of ``env``).  Where a subtask
    has no policy its template stays, so a partly learned hierarchy composes
    too; with every task learned the agent acts with primitive actions only.
    ``node``: the agent for that node of the task's hierarchy instead of its
    root (a subtask that is no task of its own, such as a stacking placement).
    """
    world, root = resolve(task)
    hierarchy = world.hierarchy(root)
    uses_primitives = any(node.primitives for nodes in hierarchy.levels for node in nodes)
    primitives = primitive_options(env) if uses_primitives else []
    top = root if node is None else hierarchy.node(node).task
    if top not in policies:
        raise ValueError(f"no policy for the root task {top!r}; policies given for {', '.join(policies) or 'nothing'}")

    def build(name: str) -> Option:
        if name not in policies:
            return world.template(name)
        spec = hierarchy.node(name)
        choices = [build(subtask) for subtask in spec.subtasks] + (primitives if spec.primitives else [])
        return world.template(name).replace_with(policies[name], choices)

    return build(top)


class OptionPolicy:
    """Acts on a raw env one primitive action at a time by running ``option`` (for example a composed agent).

    The option restarts at every episode start (the world's ``elapsed_steps``
    is 0) and whenever it ends.  It must act through primitive actions only:
    a template the world would have to grant raises an error naming it.  An
    option whose precondition fails spends a step doing nothing, which on a
    raw env is the world's ``idle_action()`` where it has one.
    """

    def __init__(self, option: Option, env: gym.Env) -> None:
        self.option, self.world = option, env.unwrapped
        self._execution = None

    def act(self, observation: Any) -> Any:
        """The next primitive action, every choice on the way answered at once."""
        steps = self.next_action(observation)
        try:
            choice = next(steps)
            while True:
                choice = steps.send(decide([choice])[0])
        except StopIteration as result:
            return result.value

    def next_action(self, observation: Any) -> Generator[Choice, int, Any]:
        """The next primitive action, as a generator that yields each :class:`Choice` the option asks on the way
        (to be answered with the chosen index) and returns the action: drivers of many worlds batch the choices."""
        restart = self._execution is None or self.world.elapsed_steps == 0
        while True:
            try:
                if restart:
                    self._execution = self.option.execute(self.world, observation)
                    command = next(self._execution)
                else:
                    command = self._execution.send(observation)
                while isinstance(command, Choice):
                    command = self._execution.send((yield command))
                return self._checked(command)
            except StopIteration:
                if restart:
                    raise RuntimeError(f"option {self.option.name!r} ended without taking a step") from None
                restart = True

    def predict(
        self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[Any, None]:
        """stable-baselines3's signature, for tools that expect it."""
        return self.act(observation), None

    def _checked(self, command: Any) -> Any:
        if isinstance(command, Grant) and command.outcome is None and hasattr(self.world, "idle_action"):
            return self.world.idle_action()  # an option that could not start: a step of doing nothing
        if isinstance(command, Grant):
            raise RuntimeError(
                f"{self.option.name!r} reached {command.source!r}, a template only the world can carry out "
                f"(it grants {command.outcome!r}): replace it by a learned option to act on the raw environment"
            )
        return command
