"""Scoring a user's agent on a task's protocol: ``ot-bench evaluate TASK --agent MODULE:FACTORY``.

The factory is any callable named ``module.path:name`` (or ``path/to/file.py:name``);
it may take the keyword arguments ``env`` (the task's Gymnasium env), ``seed``
(the run's seed) and ``task`` (``"craft/get-gold"``), and returns either

* a **policy**: an object with ``act(observation)``, or with stable-baselines3's
  ``predict(observation, deterministic=True)`` (any sb3 model), or a callable
  observation -> action.  It is scored once on the protocol's evaluation seeds
  (the ``policy`` protocol).
  On a multi-agent task (``ot-bench list`` shows its agents) the env's
  observation is the dict of every agent's observation and its action the
  dict of their actions: the policy maps one to the other, or it is one
  policy of a single agent's observation that every agent plays (wrap it in
  :class:`SharedPolicy`; an sb3 model trained on one agent's observations,
  SuperSuit's parameter sharing, is taken as one).
* a **learner**: an object with ``learn(env, budget, callback)``.  It trains on
  ``env`` (the task env, truncated once ``budget`` environment steps are spent;
  a reset after that raises :class:`BudgetSpent`) and calls ``callback(policy)``
  with its current policy at least once per episode; the callback evaluates
  the policy every ``eval_every`` steps and returns False once the budget is
  spent (the ``learning`` protocol: the curve, the steps and episodes to the
  threshold, the area under the curve).  An sb3 model is trained this way with
  ``--protocol learning``.

An episode that crashes or runs past ``--episode-timeout`` is recorded as such and
the evaluation goes on; the record is rewritten atomically after every episode
(policy) or evaluation (learning), so an interruption loses nothing measured, and
``--resume`` carries on where it stopped (whole seeds of a learner).
"""

from __future__ import annotations

import datetime
import importlib
import importlib.util
import inspect
import os
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym

from . import records
from .evaluation import Protocol, play, summarize
from .registry import resolve
from .runs import provenance

PROTOCOLS = ("auto", "policy", "learning")


class AgentError(ValueError):
    """The agent cannot be loaded or does not have the shape the protocol needs."""


def load_factory(spec: str) -> Callable[..., Any]:
    """``"my_pkg.agents:make_agent"`` or ``"path/to/file.py:make_agent"`` -> the callable it names."""
    module_name, colon, attribute = spec.partition(":")
    if not colon or not module_name or not attribute:
        raise AgentError(
            f"invalid --agent {spec!r}: use MODULE:FACTORY or FILE.py:FACTORY, e.g. my_pkg.agents:make_agent or "
            "examples/my_agent.py:make_policy"
        )
    try:
        if module_name.endswith(".py"):
            path = Path(module_name)
            if not path.is_file():
                raise AgentError(f"invalid --agent {spec!r}: file {module_name!r} does not exist")
            loader = importlib.util.spec_from_file_location(path.stem, path)
            module = importlib.util.module_from_spec(loader)
            loader.loader.exec_module(module)
        else:
            module = importlib.import_module(module_name)
    except AgentError:
        raise
    except Exception as error:  # the user's module failing to import is bad input, said in one line
        reason = f"{type(error).__name__}: {error}"
        raise AgentError(f"invalid --agent {spec!r}: importing {module_name!r} failed: {reason}") from None
    factory = getattr(module, attribute, None)
    if not callable(factory):
        public = sorted(
            n for n, v in vars(module).items()
            if callable(v) and not n.startswith("_") and getattr(v, "__module__", None) == module.__name__
        )  # fmt: skip
        raise AgentError(
            f"invalid --agent {spec!r}: {module_name!r} has no callable {attribute!r}; its callables: "
            + (", ".join(public) or "none")
        )
    return factory


def build(factory: Callable[..., Any], **available: Any) -> Any:
    """Call ``factory`` with those of ``env``, ``seed`` and ``task`` it takes."""
    try:
        parameters = inspect.signature(factory).parameters
    except (TypeError, ValueError):  # builtins and the like: no signature to read
        return factory()
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in parameters.values()):
        return factory(**available)
    return factory(**{name: value for name, value in available.items() if name in parameters})


def _is_sb3(agent: Any) -> bool:
    try:
        from stable_baselines3.common.base_class import BaseAlgorithm
    except ImportError:  # pragma: no cover - sb3 is a dependency
        return False
    return isinstance(agent, BaseAlgorithm)


def protocol_of(agent: Any, asked: str = "auto") -> str:
    """``policy`` or ``learning``: what ``asked`` says, or (``auto``) a learner's protocol for anything with a
    ``learn`` method that is no stable-baselines3 model, else the policy protocol."""
    if asked not in PROTOCOLS:
        raise AgentError(f"unknown protocol {asked!r}; valid: {', '.join(PROTOCOLS)}")
    learns = callable(getattr(agent, "learn", None))
    if asked == "auto":
        return "learning" if learns and not _is_sb3(agent) else "policy"
    if asked == "learning" and not learns:
        raise AgentError(f"the agent ({type(agent).__name__}) has no learn(env, budget, callback) method")
    if asked == "policy":
        as_policy(agent)  # refuses an agent that cannot act
    return asked


def as_policy(agent: Any) -> Callable[[Any], Any]:
    """An observation -> action function for ``agent`` (``act``, sb3's ``predict``, or itself)."""
    if isinstance(agent, SharedPolicy) or callable(getattr(agent, "act", None)):
        return agent.act
    if callable(getattr(agent, "predict", None)):
        return lambda observation: agent.predict(observation, deterministic=True)[0]
    if callable(agent):
        return agent
    raise AgentError(
        f"the agent ({type(agent).__name__}) cannot act: give it act(observation) or predict(observation), "
        "or return a callable from the factory"
    )


class SharedPolicy:
    """One policy that every agent of a multi-agent task plays on its own observation (parameter sharing): the
    dict of agents' observations -> the dict of their actions.  ``policy`` is anything :func:`as_policy` takes."""

    def __init__(self, policy: Any) -> None:
        self.policy, self.act_one = policy, as_policy(policy)

    def act(self, observations: dict[str, Any]) -> dict[str, Any]:
        if not hasattr(observations, "items"):
            raise AgentError(
                f"SharedPolicy plays a multi-agent task, the dict of agents' observations; got {observations!r:.80}"
            )
        return {agent: self.act_one(observation) for agent, observation in observations.items()}


def team_policy(agent: Any, env: gym.Env) -> Callable[[Any], Any]:
    """``agent``'s observation -> action function on ``env``; on a multi-agent task's env (a dict of agents'
    observations) an sb3 model of one agent's observation plays every agent, as :class:`SharedPolicy`."""
    space = getattr(agent, "observation_space", None)
    per_agent = isinstance(env.observation_space, gym.spaces.Dict) and space in env.observation_space.spaces.values()
    return SharedPolicy(agent).act if per_agent and _is_sb3(agent) else as_policy(agent)


class BudgetSpent(RuntimeError):
    """The learning protocol's budget of environment steps is spent."""


class BudgetEnv(gym.Wrapper):
    """The task env a learner trains on: counts steps and finished episodes, truncates at the budget."""

    def __init__(self, env: gym.Env, budget: int) -> None:
        super().__init__(env)
        self.budget, self.steps, self.episodes = budget, 0, 0

    def reset(self, **kwargs: Any) -> Any:
        if self.steps >= self.budget:
            raise BudgetSpent(f"the budget of {self.budget} environment steps is spent")
        return self.env.reset(**kwargs)

    def step(self, action: Any) -> Any:
        if self.steps >= self.budget:
            raise BudgetSpent(f"the budget of {self.budget} environment steps is spent")
        observation, reward, terminated, truncated, info = self.env.step(action)
        self.steps += 1
        truncated = truncated or self.steps >= self.budget
        self.episodes += terminated or truncated
        return observation, reward, terminated, truncated, info


class Evaluation:
    """One agent on one task, seed by seed, into a record file rewritten after every episode or evaluation."""

    def __init__(
        self, task: str, factory: Callable[..., Any], method: str, out: str | os.PathLike, protocol: Protocol,
        kind: str, config: dict[str, Any], code: dict[str, str] | None = None, episode_timeout: float | None = None,
        resume: bool = False, progress: Callable[[str], None] = lambda line: None,
    ) -> None:  # fmt: skip
        self.task, self.factory, self.out, self.protocol = task, factory, Path(out), protocol
        self.timeout, self.say = episode_timeout, progress
        world, name = resolve(task)
        self.env_id = world.env_id(name)
        fresh = records.new(task, method, protocol, kind, config, code=code)
        if self.out.exists():
            if not resume:
                message = f"{self.out} holds a record already: continue it with --resume, or use another --out"
                raise FileExistsError(message)
            self.record = records.load(self.out)
            keys = ("task", "method", "protocol", "config")
            mismatched = [k for k in keys if self.record[k] != fresh[k]]
            if mismatched:
                raise ValueError(f"cannot resume {self.out}: it was made with a different {', '.join(mismatched)}")
        elif resume:
            raise FileNotFoundError(f"nothing to resume: {self.out} does not exist")
        else:
            self.record = fresh
        self.kind = kind

    def run(self, seeds: Sequence[int]) -> dict[str, Any]:
        done = {run["seed"]: run for run in self.record["runs"]}
        for seed in seeds:
            previous = done.get(seed)
            if previous is not None and previous["status"] != "incomplete":
                self.say(f"seed {seed}: already in {self.out}, skipped")
                continue
            envs = [gym.make(self.env_id) for _ in range(1 if self.kind == "policy" else 2)]
            try:
                if self.kind == "policy":
                    self._policy_run(seed, previous, *envs)
                else:
                    self._learning_run(seed, *envs)
            finally:
                for env in envs:
                    env.close()
        return self.record

    # -- the two protocols --------------------------------------------------------------------

    def _policy_run(self, seed: int, previous: dict[str, Any] | None, env: gym.Env) -> None:
        started = time.perf_counter()
        run = previous or self._new_run(seed, budget=None)
        spent = run["runtime_s"] or 0.0
        try:
            policy = team_policy(build(self.factory, env=env, seed=seed, task=self.task), env)
        except Exception as error:  # a factory that fails is this seed's result
            self._crashed(run, error, spent + time.perf_counter() - started)
            return
        episodes = run.get("episodes", [])
        for world_seed in self.protocol.seeds[len(episodes) :]:
            episodes.append(play(policy, env, world_seed, self.timeout))
            run.update(episodes=episodes, final=self._final(episodes), runtime_s=spent + time.perf_counter() - started)
            self._save(run)
        run["status"] = "complete"
        self._save(run)
        self.say(self._summary(run))

    def _learning_run(self, seed: int, train_env: gym.Env, evaluation_env: gym.Env) -> None:
        budget = self.protocol.budget
        env = BudgetEnv(train_env, budget)
        run = self._new_run(seed, budget)
        started = time.perf_counter()
        next_evaluation = self.protocol.eval_every

        def evaluate_now(policy: Any) -> None:
            act = team_policy(policy, evaluation_env)
            episodes = [play(act, evaluation_env, s, self.timeout) for s in self.protocol.seeds]
            score = summarize(episodes)
            point = {"env_steps": env.steps, "episodes": env.episodes, "success": score["success"]}
            point.update({"return": score["return"], "failed": score["failed"]})
            run["curve"].append(point)
            run["episodes"] = episodes
            run["final"] = {**self._final(episodes), "env_steps": env.steps, "episodes": env.episodes}
            run["runtime_s"] = time.perf_counter() - started
            self._save(run)
            self.say(f"seed {seed}: {env.steps} steps, {env.episodes} episodes, success {score['success']:.2f}")

        def callback(policy: Any = None) -> bool:
            nonlocal next_evaluation
            if env.steps >= next_evaluation:
                evaluate_now(agent if policy is None else policy)
                next_evaluation = (env.steps // self.protocol.eval_every + 1) * self.protocol.eval_every
            return env.steps < budget

        try:
            agent = build(self.factory, env=env, seed=seed, task=self.task)
            learn = _sb3_learn(agent) if _is_sb3(agent) else agent.learn
            learn(env, budget, callback)
        except BudgetSpent:
            pass  # the learner reset past the budget: its training is over
        except Exception as error:
            self._crashed(run, error, time.perf_counter() - started)
            return
        if not run["curve"] or run["curve"][-1]["env_steps"] < env.steps:
            evaluate_now(agent)  # the final policy, wherever the learner stopped
        run["status"] = "complete"
        self._save(run)
        self.say(self._summary(run))

    # -- the record ---------------------------------------------------------------------------

    def _new_run(self, seed: int, budget: int | None) -> dict[str, Any]:
        machine = provenance()
        return {
            "seed": seed, "status": "incomplete", "budget": budget, "curve": [], "episodes": [],
            "final": {"success": None, "return": None, "env_steps": None, "episodes": None, "failed": 0},
            "commit": machine["git_commit"], "hardware": machine["hardware"],  # the suite's commit
            "runtime_s": None, "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        }  # fmt: skip

    @staticmethod
    def _final(episodes: list[dict[str, Any]]) -> dict[str, Any]:
        score = summarize(episodes)
        return {"success": score["success"], "return": score["return"], "env_steps": None, "episodes": None,
                "failed": score["failed"]}  # fmt: skip

    def _crashed(self, run: dict[str, Any], error: Exception, runtime: float) -> None:
        run.update(status="crashed", error=f"{type(error).__name__}: {error}", runtime_s=runtime)
        self._save(run)
        self.say(f"seed {run['seed']}: crashed: {run['error']}")

    def _save(self, run: dict[str, Any]) -> None:
        measured = {key: value for key, value in run.items() if key not in records.DERIVED}
        run.update(records.finish_run(measured, self.record["protocol"]))
        self.record = records.add_runs(self.record, [run])
        self.out.parent.mkdir(parents=True, exist_ok=True)
        records.write(self.out, self.record)

    def _summary(self, run: dict[str, Any]) -> str:
        final = run["final"]
        failed = f", {final['failed']} episodes failed" if final.get("failed") else ""
        reached = run.get("steps_to_threshold")
        threshold = f", threshold reached at {reached} steps" if reached is not None else ""
        return (
            f"seed {run['seed']}: success {final['success']:.2f}, return {final['return']:.2f} over "
            f"{len(run['episodes'])} episodes{failed}{threshold}"
        )


def _sb3_learn(model: Any) -> Callable[[gym.Env, int, Callable[[Any], bool]], Any]:
    """A stable-baselines3 model as a learner: trained on the protocol's env, the callback at every step."""
    from stable_baselines3.common.callbacks import BaseCallback

    class Evaluate(BaseCallback):
        def __init__(self, callback: Callable[[Any], bool]) -> None:
            super().__init__()
            self.protocol_callback = callback

        def _on_step(self) -> bool:
            return bool(self.protocol_callback(self.model))

    def learn(env: gym.Env, budget: int, callback: Callable[[Any], bool]) -> Any:
        model.set_env(env)
        return model.learn(total_timesteps=budget, callback=Evaluate(callback), reset_num_timesteps=False)

    return learn


# -- the floor and the ceiling: agents every task has ---------------------------------------------


def random_agent(env: gym.Env, seed: int = 0) -> Callable[[Any], Any]:
    """Uniformly random actions from the task's action space (the floor of every leaderboard)."""
    space = env.action_space
    space.seed(seed)
    return lambda observation: space.sample()


def scripted_expert(env: gym.Env, task: str) -> Any:
    """The task's scripted expert (the ceiling): it plays the raw env with primitive actions."""
    world, _ = resolve(task)
    if world.expert is None:
        raise ValueError(f"the {world.name} world has no scripted expert (World.expert)")
    return world.expert(env)


__all__ = [
    "AgentError", "BudgetEnv", "BudgetSpent", "Evaluation", "SharedPolicy", "load_factory", "random_agent",
    "scripted_expert", "team_policy",
]  # fmt: skip
