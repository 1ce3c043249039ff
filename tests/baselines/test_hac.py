"""HAC's written-out DDPG step against autograd's and torch.optim's."""

import copy

import numpy as np
import torch

from ot_bench.baselines.hac import Level

CONFIG = {"hidden": 16, "horizon": 10, "actor_learning_rate": 0.01, "critic_learning_rate": 0.02, "memory_size": 64}


def test_the_written_out_step_is_autograd_s_ddpg_step_and_torch_s_adam():
    torch.manual_seed(0)
    low, high = np.array([-1.0, 0.0, 2.0]), np.array([1.0, 0.5, 6.0])  # uneven ranges: the scale and the centre
    level = Level(5, 4, low, high, CONFIG, seed=0)
    rng = np.random.default_rng(1)
    for _ in range(64):
        level.store(rng.normal(size=5), rng.normal(size=4), rng.uniform(low, high), -float(rng.integers(2)),
                    rng.normal(size=5), bool(rng.random() < 0.3))  # fmt: skip
    actor, critic, actor_target, critic_target = (
        copy.deepcopy(network).requires_grad_(True)
        for network in (level.actor, level.critic, level.actor_target, level.critic_target)
    )
    actor_adam = torch.optim.Adam(actor.parameters(), lr=0.01)
    critic_adam = torch.optim.Adam(critic.parameters(), lr=0.02)
    centre, scale = torch.as_tensor(level.centre), torch.as_tensor(level.scale)

    def value(network, inputs, action):
        return -10.0 * torch.sigmoid(network(torch.cat([inputs, action], dim=1)))

    for _ in range(4):
        batch = level.memory.sample(16, rng)
        observations, actions, rewards, next_observations, dones = batch
        with torch.no_grad():
            next_action = centre + scale * torch.tanh(actor_target(next_observations))
            goal = rewards + 0.9 * (1.0 - dones) * value(critic_target, next_observations, next_action)
        critic_loss = torch.nn.functional.mse_loss(value(critic, observations, actions), goal)
        critic_adam.zero_grad()
        critic_loss.backward()
        critic_adam.step()
        actor_loss = -value(critic, observations, centre + scale * torch.tanh(actor(observations))).mean()
        actor_adam.zero_grad()
        actor_loss.backward()
        actor_adam.step()
        level.step(batch, 0.9)
    for ours, theirs in [*zip(level.actor.parameters(), actor.parameters(), strict=True),
                         *zip(level.critic.parameters(), critic.parameters(), strict=True)]:  # fmt: skip
        torch.testing.assert_close(ours, theirs.detach(), rtol=1e-4, atol=1e-6)
    assert level.actor_optimizer.steps == level.critic_optimizer.steps == 4
    pairs = zip(level.actor.parameters(), level.actor_target.parameters(), strict=True)
    # the step moved every actor parameter; the target copies move only in update
    assert all(not torch.equal(online, target) for online, target in pairs)


def test_soft_target_updates_move_the_copies_by_tau():
    torch.manual_seed(0)
    level = Level(5, 4, np.full(2, -1.0), np.full(2, 1.0), {**CONFIG, "memory_size": 8}, seed=0)
    rng = np.random.default_rng(1)
    for _ in range(8):
        level.store(rng.normal(size=5), rng.normal(size=4), rng.uniform(-1, 1, 2), -1.0, rng.normal(size=5), False)
    before = [t.clone() for t, _ in level.targets]
    level.update(1, 8, 0.9, 0.25)
    for (target, online), old in zip(level.targets, before, strict=True):
        torch.testing.assert_close(target, old + 0.25 * (online - old))
