"""Small MLPs with written-out updates: parameters in one flat tensor, the backward pass by hand, Adam on the tensor.

For the reference learners' networks (two or three hidden layers of 64-128
units, batches of 32-256) autograd's and ``torch.optim``'s bookkeeping cost as
much as the arithmetic, and every ``torch.optim`` optimizer imports torch's
compiler (1-2 s at start-up).  So the learners keep an ``nn.Sequential`` of
``Linear`` and ``ReLU`` (its ``state_dict`` is the checkpoint's) whose
parameters are views of one flat tensor (:func:`flatten`): an optimizer step,
a target copy or a soft target update is then one op.  :func:`activations` is
the forward pass, keeping each layer's output; :func:`backward` writes each
layer's gradients into views of the optimizer's flat gradient
(:func:`gradient_views`), and :class:`Adam` applies them.  Tests hold each
learner's step to autograd's and ``torch.optim.Adam``'s.
"""

from __future__ import annotations

from itertools import pairwise
from typing import Any

import torch
from torch import nn

Layers = list[tuple[torch.Tensor, torch.Tensor]]  # each Linear's (weight, bias)


def mlp(n_inputs: int, n_outputs: int, hidden: int, hidden_layers: int) -> nn.Sequential:
    """``hidden_layers`` Linear + ReLU layers of ``hidden`` units, then a Linear to ``n_outputs``."""
    sizes = [n_inputs] + [hidden] * hidden_layers
    layers: list[nn.Module] = []
    for n_in, n_out in pairwise(sizes):
        layers += [nn.Linear(n_in, n_out), nn.ReLU()]
    return nn.Sequential(*layers, nn.Linear(sizes[-1], n_outputs))


def flatten(network: nn.Module) -> torch.Tensor:
    """Moves ``network``'s parameters into one flat tensor, which it returns: they become views of it.

    The parameters stop requiring gradients: the update computes its own.
    """
    flat = torch.cat([parameter.detach().reshape(-1) for parameter in network.parameters()])
    start = 0
    for parameter in network.parameters():
        parameter.data = flat[start : start + parameter.numel()].view_as(parameter)
        start += parameter.numel()
    network.requires_grad_(False)
    return flat


def linear_layers(network: nn.Sequential) -> Layers:
    return [(layer.weight, layer.bias) for layer in network if isinstance(layer, nn.Linear)]


def gradient_views(gradient: torch.Tensor, layers: Layers) -> Layers:
    """Each layer's (weight, bias) gradient: the parts of the flat ``gradient`` where its parameters lie in theirs."""

    def view(parameter: torch.Tensor) -> torch.Tensor:
        return gradient.as_strided(parameter.shape, parameter.stride(), parameter.storage_offset())

    return [(view(weight), view(bias)) for weight, bias in layers]


def activations(layers: Layers, inputs: torch.Tensor) -> list[torch.Tensor]:
    """The inputs, then each layer's output (ReLU after all but the last): the network's output is the last."""
    outputs = [inputs]
    for i, (weight, bias) in enumerate(layers):
        output = torch.addmm(bias, outputs[-1], weight.T)
        outputs.append(output.relu_() if i < len(layers) - 1 else output)
    return outputs


def backward(
    layers: Layers, outputs: list[torch.Tensor], upstream: torch.Tensor, gradients: Layers | None,
    to_inputs: bool = False,
) -> torch.Tensor | None:  # fmt: skip
    """Back through the layers from ``upstream`` (d loss / d output), given :func:`activations`' ``outputs``.

    Writes each layer's gradients into ``gradients`` (none: the parameters'
    gradients are not needed) and returns d loss / d inputs if ``to_inputs``.
    """
    for i in reversed(range(len(layers))):
        if gradients is not None:
            weight_gradient, bias_gradient = gradients[i]
            torch.mm(upstream.T, outputs[i], out=weight_gradient)
            torch.sum(upstream, 0, out=bias_gradient)
        if i:
            upstream = (upstream @ layers[i][0]).mul_(outputs[i] > 0)  # through the ReLU
        elif to_inputs:
            return upstream @ layers[0][0]
    return None


class Adam:
    """``torch.optim.Adam``'s update (no weight decay, no AMSGrad) of one flat tensor of parameters.

    ``grad`` is the tensor to write the gradient into; :meth:`step` applies it
    with torch's fused Adam kernel, ``torch.optim.Adam(fused=True)``'s (one pass
    over the parameters: half the time of the same update in separate ops),
    without importing ``torch.optim``.
    """

    def __init__(self, parameters: torch.Tensor, lr: float, betas: tuple[float, float] = (0.9, 0.999),
                 eps: float = 1e-8) -> None:  # fmt: skip
        self.parameters, self.lr, self.betas, self.eps = parameters, lr, betas, eps
        self.grad = torch.zeros_like(parameters)
        self.first, self.second = torch.zeros_like(parameters), torch.zeros_like(parameters)
        self._step = torch.zeros(())  # the kernel's step count, a tensor
        self.steps = 0

    def step(self) -> None:
        self.steps += 1
        self._step.fill_(self.steps)
        (beta1, beta2) = self.betas
        torch._fused_adam_(
            [self.parameters], [self.grad], [self.first], [self.second], [], [self._step], lr=self.lr, beta1=beta1,
            beta2=beta2, weight_decay=0.0, eps=self.eps, amsgrad=False, maximize=False,
        )  # fmt: skip

    def state_dict(self) -> dict[str, Any]:
        return {"first": self.first, "second": self.second, "steps": self.steps}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if "first" not in state:
            raise ValueError(
                "this checkpoint's optimizer state is torch.optim's, from an older ot-bench: train the run again"
            )
        self.first.copy_(state["first"])
        self.second.copy_(state["second"])
        self.steps = state["steps"]
