"""ippo: PPO with one network shared by every agent (independent PPO, parameter sharing) on a multi-agent task.

After cleanrl's ``ppo.py``, to be read top to bottom: ``num_envs`` copies of
the task's PettingZoo parallel env (its ``pettingzoo_id``) play at once, and
every agent of every env is one row of the batch, so one forward pass of the
shared network acts for ``num_envs * agents`` players.  Each agent's
observation is followed by its agent's one-hot (``agent_id``), so the shared
network can play each player's part.  Every ``num_steps`` steps of the envs
the rollout's advantages are estimated with GAE per agent (a finished episode
cuts the bootstrap) and the network takes ``update_epochs`` passes of clipped
PPO over minibatches of it.  A step is one step of a game (every agent's
action), the unit of the task's budget and of ``ot-bench train``'s steps/s.

``mappo`` is the same learner with a centralised critic (``central_critic``):
each agent's value from the observations of all the env's agents, then its
one-hot; the actor still acts on the agent's own observation.

Every ``eval_every`` steps the greedy shared policy plays the evaluation seeds
on the task's Gymnasium env (the dict of agents, :func:`ot_bench.evaluation.evaluate`).
Hyperparameters: ``configs/ippo/<world>.toml``.  A checkpoint holds the
network, the optimizer, the generators, the counters, the rollout so far and
each env's episode in progress (its seed and actions:
:class:`~ot_bench.baselines.checkpoint.EpisodeLog`); a resumed run plays those
episodes again to where they were, and goes on as the uninterrupted run.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pettingzoo
import torch
from gymnasium import spaces
from torch import nn
from torch.distributions.categorical import Categorical

from ot_bench.evaluation import evaluate

from . import checkpoint
from .learner import Callback, SinglePolicyLearner


def layer_init(layer: nn.Linear, std: float = np.sqrt(2), bias_const: float = 0.0) -> nn.Linear:
    """cleanrl's orthogonal initialisation."""
    torch.nn.init.orthogonal_(layer.weight, std)
    torch.nn.init.constant_(layer.bias, bias_const)
    return layer


class SharedAgent(nn.Module):
    """The actor and the critic every agent shares (cleanrl's ``Agent``)."""

    def __init__(self, n_inputs: int, n_critic_inputs: int, n_actions: int, hidden: int) -> None:
        super().__init__()
        self.critic = nn.Sequential(
            layer_init(nn.Linear(n_critic_inputs, hidden)), nn.Tanh(),
            layer_init(nn.Linear(hidden, hidden)), nn.Tanh(),
            layer_init(nn.Linear(hidden, 1), std=1.0),
        )  # fmt: skip
        self.actor = nn.Sequential(
            layer_init(nn.Linear(n_inputs, hidden)), nn.Tanh(),
            layer_init(nn.Linear(hidden, hidden)), nn.Tanh(),
            layer_init(nn.Linear(hidden, n_actions), std=0.01),
        )  # fmt: skip

    def get_value(self, x: torch.Tensor) -> torch.Tensor:
        return self.critic(x)

    def get_action_and_value(
        self, x: torch.Tensor, critic_x: torch.Tensor, action: torch.Tensor | None = None
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        probs = Categorical(logits=self.actor(x))
        if action is None:
            action = probs.sample()
        return action, probs.log_prob(action), probs.entropy(), self.critic(critic_x)


class IPPO(SinglePolicyLearner):
    """Parameter-shared PPO over the agents of ``num_envs`` PettingZoo parallel envs of a multi-agent task."""

    name = "ippo"
    families = ("ippo",)
    multi_agent = True

    def __init__(self, task: str, config: dict[str, Any] | None = None, seed: int = 0) -> None:
        super().__init__(task, config, seed)
        parallel_id = self.world.pettingzoo_id_of(self.root)
        if parallel_id is None:
            raise ValueError(f"ippo plays a task's PettingZoo parallel env; {task} has none (World.pettingzoo_id)")
        c = self.config
        self.envs = [pettingzoo.make("parallel", parallel_id) for _ in range(c["num_envs"])]
        self.agents = list(self.envs[0].possible_agents)
        observation_space, action_space = (
            self.envs[0].observation_space(self.agents[0]),
            self.envs[0].action_space(self.agents[0]),
        )
        if not isinstance(observation_space, spaces.Box) or not isinstance(action_space, spaces.Discrete):
            raise ValueError(f"ippo needs vector observations and discrete actions; {task} has {observation_space}")
        self.n_actions = int(action_space.n)
        self.identities = (
            np.eye(len(self.agents), dtype=np.float32) if c["agent_id"] else np.zeros((len(self.agents), 0), np.float32)
        )
        n_observation = int(np.prod(observation_space.shape))
        n_inputs = n_observation + self.identities.shape[1]
        # mappo's critic sees every agent's observation (then the agent's one-hot), ippo's the actor's inputs
        n_critic = n_observation * len(self.agents) + self.identities.shape[1] if c["central_critic"] else n_inputs
        self.network = SharedAgent(n_inputs, n_critic, self.n_actions, c["hidden"])
        self.optimizer = torch.optim.Adam(self.network.parameters(), lr=c["learning_rate"], eps=1e-5)
        self.rng = np.random.default_rng(seed)  # the training episodes' seeds
        self.updates = 0
        self._observations: np.ndarray | None = None  # (envs, agents, inputs) of the running episodes
        self._episodes = [checkpoint.EpisodeLog() for _ in self.envs]  # each env's, for a checkpoint taken in them
        self._rollout = self._new_rollout()
        self._rollout_step = 0  # the rollout's steps taken so far
        self._eval_envs: list[gym.Env] = []

    # -- acting -------------------------------------------------------------------------------------------

    def _inputs(self, observations: dict[str, Any]) -> np.ndarray:
        """One env's agents' rows: each observation flattened, then its agent's one-hot."""
        rows = np.stack([np.asarray(observations[agent], dtype=np.float32).ravel() for agent in self.agents])
        return np.concatenate([rows, self.identities], axis=1)

    def critic_view(self, inputs: torch.Tensor) -> torch.Tensor:
        """What the critic sees of ``(..., agents, inputs)`` rows: its own row, or with ``central_critic`` (mappo)
        the observations of all the env's agents, then its own one-hot."""
        if not self.config["central_critic"]:
            return inputs
        k = self.identities.shape[1]
        observations, identities = inputs[..., : inputs.shape[-1] - k], inputs[..., inputs.shape[-1] - k :]
        everyone = observations.flatten(-2).unsqueeze(-2).expand(*observations.shape[:-1], -1)
        return torch.cat([everyone, identities], dim=-1)

    def act(self, observation: dict[str, Any]) -> dict[str, int]:
        """The greedy action of every agent, from the task's Gymnasium env's dict of observations."""
        with torch.no_grad():
            logits = self.network.actor(torch.from_numpy(self._inputs(observation)))
        return dict(zip(self.agents, logits.argmax(dim=1).tolist(), strict=True))

    def policy(self, env: gym.Env) -> IPPO:
        return self

    def _reset(self, index: int) -> np.ndarray:
        self._episodes[index].start(int(self.rng.integers(2**31)))
        observations, _ = self.envs[index].reset(seed=self._episodes[index].seed)
        return self._inputs(observations)

    def _new_rollout(self) -> dict[str, torch.Tensor]:
        """The rollout's tensors, ``(steps, envs, agents)``, and ``next_done``: the agents' after its last step."""
        c = self.config
        shape = (c["num_steps"], c["num_envs"], len(self.agents))
        rollout = {key: torch.zeros(shape) for key in ("actions", "logprobs", "rewards", "dones", "values")}
        return {**rollout, "inputs": torch.zeros((*shape, self.network.actor[0].in_features)),
                "next_done": torch.zeros(shape[1:])}  # fmt: skip

    # -- learning -----------------------------------------------------------------------------------------

    def learn(self, budget: int, callback: Callback | None = None) -> IPPO:
        """Rollouts of ``num_steps`` steps of every env, each followed by a PPO update, until ``budget`` steps."""
        c = self.config
        n_envs, n_steps, n_agents = c["num_envs"], c["num_steps"], len(self.agents)
        shape = (n_steps, n_envs, n_agents)
        rollout = self._rollout
        inputs, actions, logprobs, rewards, dones, values = (
            rollout[key] for key in ("inputs", "actions", "logprobs", "rewards", "dones", "values")
        )
        if self._observations is None:  # new episodes, or those of a checkpoint played again to where they were
            self._observations = np.stack([
                self._inputs(log.replay(env)[0]) if log.running else self._reset(i)
                for i, (log, env) in enumerate(zip(self._episodes, self.envs, strict=True))
            ])  # fmt: skip
        next_obs, next_done = torch.from_numpy(self._observations), rollout["next_done"]

        # A rollout begun (a checkpoint taken in it) is played to its end and learned from, as it would have been.
        while self.env_steps < budget or self._rollout_step > 0:
            if c["anneal_lr"] and self._rollout_step == 0:  # linearly to 0 over the budget
                self.optimizer.param_groups[0]["lr"] = max(1.0 - self.env_steps / budget, 0.0) * c["learning_rate"]

            for step in range(self._rollout_step, n_steps):
                inputs[step], dones[step] = next_obs, next_done
                with torch.no_grad():
                    action, logprob, _, value = self.network.get_action_and_value(
                        next_obs.reshape(n_envs * n_agents, -1),
                        self.critic_view(next_obs).reshape(n_envs * n_agents, -1),
                    )
                actions[step], logprobs[step] = action.view(n_envs, n_agents), logprob.view(n_envs, n_agents)
                values[step] = value.view(n_envs, n_agents)
                chosen = action.view(n_envs, n_agents).tolist()
                observations, ended = self._observations, np.zeros(n_envs, dtype=bool)
                for index, env in enumerate(self.envs):
                    self._episodes[index].add(dict(zip(self.agents, chosen[index], strict=True)))
                    following, reward, terminated, truncated, _ = env.step(self._episodes[index].actions[-1])
                    rewards[step, index] = torch.tensor([reward[agent] for agent in self.agents])
                    ended[index] = all(terminated.values()) or all(truncated.values())
                    observations[index] = self._reset(index) if ended[index] else self._inputs(following)
                self.env_steps += n_envs
                self.episodes += int(ended.sum())
                next_obs = torch.from_numpy(observations)
                next_done[:] = torch.from_numpy(np.repeat(ended[:, None], n_agents, axis=1).astype(np.float32))
                self._rollout_step = step + 1
                if self.env_steps >= self._next_eval:
                    self._next_eval += c["eval_every"]
                    self._evaluate(callback)
            self._rollout_step = 0

            # Advantages by GAE, per (env, agent), bootstrapped from the value after the rollout.
            with torch.no_grad():
                critic_x = self.critic_view(next_obs).reshape(n_envs * n_agents, -1)
                next_value = self.network.get_value(critic_x).view(n_envs, n_agents)
                advantages = torch.zeros(shape)
                last = torch.zeros((n_envs, n_agents))
                for t in reversed(range(n_steps)):
                    following_value = next_value if t == n_steps - 1 else values[t + 1]
                    not_done = 1.0 - (next_done if t == n_steps - 1 else dones[t + 1])
                    delta = rewards[t] + c["gamma"] * following_value * not_done - values[t]
                    last = delta + c["gamma"] * c["gae_lambda"] * not_done * last
                    advantages[t] = last
                returns = advantages + values

            # The batch: every (step, env, agent) one sample of the shared policy.
            b_inputs = inputs.reshape(-1, inputs.shape[-1])
            b_critic = self.critic_view(inputs).reshape(b_inputs.shape[0], -1)
            b_actions, b_logprobs = actions.reshape(-1), logprobs.reshape(-1)
            b_advantages, b_returns, b_values = advantages.reshape(-1), returns.reshape(-1), values.reshape(-1)
            batch_size = b_inputs.shape[0]
            minibatch_size = batch_size // c["num_minibatches"]
            order = np.arange(batch_size)
            for _ in range(c["update_epochs"]):
                self.rng.shuffle(order)
                for start in range(0, batch_size, minibatch_size):
                    mb = torch.from_numpy(order[start : start + minibatch_size])
                    _, new_logprob, entropy, new_value = self.network.get_action_and_value(
                        b_inputs[mb], b_critic[mb], b_actions[mb].long()
                    )
                    ratio = (new_logprob - b_logprobs[mb]).exp()
                    mb_advantages = b_advantages[mb]
                    if c["norm_adv"]:
                        mb_advantages = (mb_advantages - mb_advantages.mean()) / (mb_advantages.std() + 1e-8)
                    policy_loss = torch.max(
                        -mb_advantages * ratio, -mb_advantages * ratio.clamp(1 - c["clip_coef"], 1 + c["clip_coef"])
                    ).mean()
                    new_value = new_value.view(-1)
                    if c["clip_vloss"]:
                        clipped = b_values[mb] + (new_value - b_values[mb]).clamp(-c["clip_coef"], c["clip_coef"])
                        value_loss = (
                            0.5 * torch.max((new_value - b_returns[mb]) ** 2, (clipped - b_returns[mb]) ** 2).mean()
                        )
                    else:
                        value_loss = 0.5 * ((new_value - b_returns[mb]) ** 2).mean()
                    loss = policy_loss - c["ent_coef"] * entropy.mean() + c["vf_coef"] * value_loss
                    self.optimizer.zero_grad()
                    loss.backward()
                    nn.utils.clip_grad_norm_(self.network.parameters(), c["max_grad_norm"])
                    self.optimizer.step()
            self.updates += 1
        return self

    def _evaluate(self, callback: Callback | None) -> None:
        """The greedy shared policy on the evaluation seeds, the task's Gymnasium env."""
        if not self._eval_envs:
            self._eval_envs = list(self.world.make_many(self.root, self.config["eval_envs"]))
        self._record_score(evaluate(self.act, self._eval_envs, self._eval_seeds), callback)

    # -- checkpoints --------------------------------------------------------------------------------------

    def state_dict(self) -> dict[str, Any]:
        return {
            **super().state_dict(),
            "network": self.network.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "rng": checkpoint.generator_state(self.rng),
            "updates": self.updates,
            "episodes_running": [log.state_dict() for log in self._episodes],
            "rollout": self._rollout,
            "rollout_step": self._rollout_step,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        super().load_state_dict(state)
        self.network.load_state_dict(state["network"])
        self.optimizer.load_state_dict(state["optimizer"])
        checkpoint.set_generator_state(self.rng, state["rng"])
        self.updates = state["updates"]
        if "rollout" not in state:  # an older checkpoint kept no rollout: it resumes with fresh episodes, as then
            return
        for log, kept in zip(self._episodes, state["episodes_running"], strict=True):
            log.load_state_dict(kept)
        for key, tensor in state["rollout"].items():
            self._rollout[key].copy_(tensor)
        self._rollout_step = state["rollout_step"]


class MAPPO(IPPO):
    """ippo with a centralised critic (MAPPO, Yu et al. 2022): the value of each agent from every agent's
    observation; the actor, still shared, from its own."""

    name = "mappo"
    families = ("ippo", "mappo")
