"""Networks: an ensemble MLP evaluated in one batched call, the tanh-Gaussian actor, critics.

Both critics of a learner live in one module whose weights are shaped [E, in, out]; a forward
pass is one ``torch.baddbmm`` per layer for the whole ensemble instead of a Python loop over
modules (docs/benchmarks.md). The same module with E = 1 is the actor's trunk.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import torch
from torch import Tensor, nn

LOG_STD_MIN = -20.0
LOG_STD_MAX = 2.0


def _run_layers(h: Tensor, ws: Sequence[Tensor], bs: Sequence[Tensor],
                relu_outputs: list[Tensor] | None = None) -> Tensor:
    """The layers of an ensemble MLP on h [E, B, in]: ``baddbmm`` per layer, ReLU between;
    each ReLU output is appended to ``relu_outputs`` when given."""
    last = len(ws) - 1
    for i, (w, b) in enumerate(zip(ws, bs, strict=True)):
        h = torch.baddbmm(b, h, w)
        if i < last:
            # In place on baddbmm's fresh output (its backward does not read it; ReLU's reads
            # the result either way): no extra [E, B, H] buffer per layer.
            h = torch.relu_(h)
            if relu_outputs is not None:
                relu_outputs.append(h)
    return h


INIT_SCHEMES = ("torch", "rlkit")
"""Weight initialisations (``Config.init``; docs/decisions.md): torch's ``nn.Linear`` default,
or rlkit's, which the paper's reference code (OAC's and DSAC's) uses."""
RLKIT_HIDDEN_BIAS = 0.1
"""rlkit's ``b_init_value`` for hidden layers."""
RLKIT_CRITIC_LAST = 3e-3
"""rlkit's ``init_w`` of the critics' last layer (weights and biases uniform in +-init_w)."""
RLKIT_POLICY_LAST = 1e-3
"""rlkit's ``init_w`` of the policy's mean and log-std heads."""


class EnsembleMLP(nn.Module):
    """E independent MLPs ``in_dim -> hidden... -> out_dim`` with ReLU, weights [E, in, out].

    ``forward(x)`` takes x [B, in] (shared by all members) or [E, B, in] and returns
    [E, B, out]. ``forward(x, params=...)`` evaluates with other weights of the same shapes,
    e.g. detached ones, so that a loss can differentiate w.r.t. the input without building
    gradients for the weights (used by the actor loss).
    """

    def __init__(self, n_members: int, in_dim: int, hidden_sizes: tuple[int, ...], out_dim: int,
                 generator: torch.Generator | None = None, init: str = "torch",
                 last_bound: float = 3e-3) -> None:
        super().__init__()
        if init not in INIT_SCHEMES:
            raise ValueError(f"init={init!r}: must be one of {', '.join(INIT_SCHEMES)}")
        if n_members < 1 or in_dim < 1 or out_dim < 1:
            raise ValueError(
                f"EnsembleMLP needs n_members, in_dim, out_dim >= 1; got {n_members}, {in_dim}, "
                f"{out_dim}"
            )
        self.n_members = n_members
        self.in_dim = in_dim
        self.out_dim = out_dim
        sizes = [in_dim, *hidden_sizes, out_dim]
        self.weights = nn.ParameterList()
        self.biases = nn.ParameterList()
        n_layers = len(sizes) - 1
        for i, (fan_in, fan_out) in enumerate(zip(sizes[:-1], sizes[1:], strict=True)):
            last = i == n_layers - 1
            # Drawn on the generator's device (a CUDA generator cannot fill a CPU tensor), then
            # kept on the CPU until the owner moves the module.
            dev = generator.device if generator is not None else None
            if init == "torch":
                # torch.nn.Linear's default init (Kaiming-uniform with a = sqrt(5)), per member.
                w_bound = b_bound = 1.0 / math.sqrt(fan_in)
            elif last:
                # rlkit: the last layer's weights and biases uniform in +-init_w.
                w_bound = b_bound = last_bound
            else:
                # rlkit's fanin_init reads size[0] of nn.Linear's [out, in] weight, i.e. the
                # layer's output width; the hidden biases are the constant 0.1.
                w_bound, b_bound = 1.0 / math.sqrt(fan_out), 0.0
            w = torch.empty(n_members, fan_in, fan_out, device=dev).uniform_(
                -w_bound, w_bound, generator=generator).cpu()
            if init == "rlkit" and not last:
                b = torch.full((n_members, 1, fan_out), RLKIT_HIDDEN_BIAS)
            else:
                b = torch.empty(n_members, 1, fan_out, device=dev).uniform_(
                    -b_bound, b_bound, generator=generator).cpu()
            self.weights.append(nn.Parameter(w))
            self.biases.append(nn.Parameter(b))

    def forward(self, x: Tensor, params: list[Tensor] | None = None) -> Tensor:
        if params is None:
            # ParameterList's own iteration goes through __getitem__ and a string-index check
            # per entry (13 us against 2.5 us per forward); its _parameters dict is the list.
            ws: list[Tensor] = list(self.weights._parameters.values())  # type: ignore[arg-type]
            bs: list[Tensor] = list(self.biases._parameters.values())  # type: ignore[arg-type]
        else:
            n = len(self.weights)
            ws, bs = params[:n], params[n:]
        if x.dim() == 2:
            if x.shape[-1] != self.in_dim:
                raise ValueError(f"EnsembleMLP expects x [B, {self.in_dim}]; got {tuple(x.shape)}")
            h = x.unsqueeze(0).expand(self.n_members, -1, -1)
        elif x.dim() == 3 and x.shape[0] == self.n_members and x.shape[-1] == self.in_dim:
            h = x
        else:
            raise ValueError(
                f"EnsembleMLP expects x [B, {self.in_dim}] or [{self.n_members}, B, "
                f"{self.in_dim}]; got {tuple(x.shape)}"
            )
        return _run_layers(h, ws, bs)

    def flat_params(self) -> list[Tensor]:
        """Weights then biases, in the order ``forward(params=...)`` expects."""
        return [*self.weights, *self.biases]


def mlp_forward_keep_relu(x: Tensor, n_members: int,
                          params: list[Tensor] | tuple[Tensor, ...]) -> tuple[Tensor, list[Tensor]]:
    """``EnsembleMLP.forward(x, params)`` for x [B, in] -> ([E, B, out], the ReLU outputs
    [E, B, H] of every hidden layer), the forward half of ``mlp_input_vjp``. No graph is
    needed: call it under no_grad or on detached weights."""
    n = len(params) // 2
    relu_outputs: list[Tensor] = []
    out = _run_layers(x.unsqueeze(0).expand(n_members, -1, -1), params[:n], params[n:],
                      relu_outputs)
    return out, relu_outputs


def mlp_input_vjp(grad_out: Tensor, weights: list[Tensor] | tuple[Tensor, ...],
                  relu_outputs: list[Tensor] | tuple[Tensor, ...]) -> Tensor:
    """sum_E grad_out * d out / dx [B, in] for ``mlp_forward_keep_relu``'s output, grad_out
    [E, B, out]: the chain autograd runs, in its kernels and order (per layer from the last,
    ``threshold_backward`` against the ReLU output after the first step, then
    ``bmm(g, W^T)``; a sum over the members for the shared input)."""
    n = len(weights)
    g = grad_out
    for i in range(n - 1, -1, -1):
        if i < n - 1:
            g = torch.ops.aten.threshold_backward(g, relu_outputs[i], 0)
        g = g.bmm(weights[i].transpose(1, 2))
    return g.sum(dim=0)


class _InputGradMLP(torch.autograd.Function):
    """An ensemble MLP with fixed (detached) weights as one autograd node: x [B, in] ->
    [E, B, out], differentiable in x only: ``mlp_forward_keep_relu`` forward,
    ``mlp_input_vjp`` backward. These are the kernels autograd would run for
    ``EnsembleMLP.forward(x, detached weights)``, so the values and the input gradient are the
    same numbers (tests/test_nets.py checks ``torch.equal``); the graph is one node instead of
    about ten, which is most of the cost of an explorer's gradient at one state.
    """

    @staticmethod
    def forward(ctx: Any, x: Tensor, n_members: int, *params: Tensor) -> Tensor:  # noqa: D102
        out, relu_outputs = mlp_forward_keep_relu(x, n_members, params)
        n = len(params) // 2
        ctx.save_for_backward(*params[:n], *relu_outputs)
        ctx.n_layers = n
        return out

    @staticmethod
    @torch.autograd.function.once_differentiable
    def backward(ctx: Any, grad_out: Tensor) -> tuple[Tensor | None, ...]:  # noqa: D102
        saved = ctx.saved_tensors
        n = ctx.n_layers
        g = mlp_input_vjp(grad_out, saved[:n], saved[n:])
        return (g, None, *([None] * (2 * n)))


class QuantileCritics(nn.Module):
    """E critics Z(s, a; theta_k) with N quantile outputs each (N = 1: scalar Q critics).

    ``forward(obs [B, O], action [B, A]) -> quantiles [B, E, N]``; ``detached=True`` uses
    detached weights so no weight gradient is built (the input still gets one).
    """

    def __init__(self, obs_dim: int, act_dim: int, hidden_sizes: tuple[int, ...],
                 n_critics: int = 2, n_quantiles: int = 20,
                 generator: torch.Generator | None = None, init: str = "torch") -> None:
        super().__init__()
        self.obs_dim, self.act_dim = obs_dim, act_dim
        self.n_critics, self.n_quantiles = n_critics, n_quantiles
        self.net = EnsembleMLP(n_critics, obs_dim + act_dim, hidden_sizes, n_quantiles, generator,
                               init=init, last_bound=RLKIT_CRITIC_LAST)
        self._detached: list[Tensor] = []
        self._detached_ptrs: list[int] = []

    def detached_params(self) -> list[Tensor]:
        """Detached views of the weights (they share storage, so optimiser steps and
        ``load_state_dict`` show through), built once and rebuilt only if a parameter's
        storage moved (e.g. ``.to(device)``): the acting path calls this every env step."""
        params = self.net.flat_params()
        ptrs = [p.data_ptr() for p in params]
        if ptrs != self._detached_ptrs:
            self._detached = [p.detach() for p in params]
            self._detached_ptrs = ptrs
        return self._detached

    def forward(self, obs: Tensor, action: Tensor, detached: bool = False) -> Tensor:
        self._check_inputs(obs, action)
        x = torch.cat([obs, action], dim=-1)
        params = self.detached_params() if detached else None
        return self.net(x, params).transpose(0, 1)  # [E, B, N] -> [B, E, N]

    def action_grad_forward(self, obs: Tensor, action: Tensor) -> Tensor:
        """``forward(obs, action, detached=True)`` as one autograd node (``_InputGradMLP``):
        the same quantiles [B, E, N] and the same gradient w.r.t. the inputs, no weight
        gradients, not twice differentiable. The explorers' critic at one state per env step
        (``ActorCriticLearner.critic_fn``)."""
        self._check_inputs(obs, action)
        x = torch.cat([obs, action], dim=-1)
        out = _InputGradMLP.apply(x, self.n_critics, *self.detached_params())
        return out.transpose(0, 1)

    def _check_inputs(self, obs: Tensor, action: Tensor) -> None:
        if obs.dim() != 2 or action.dim() != 2 or obs.shape[0] != action.shape[0] \
                or obs.shape[1] != self.obs_dim or action.shape[1] != self.act_dim:
            raise ValueError(
                f"critics expect obs [B, {self.obs_dim}] and action [B, {self.act_dim}]; got "
                f"{tuple(obs.shape)} and {tuple(action.shape)}"
            )


class ExplorerCritic:
    """The online critics as an explorer's ``CriticFn``: calling it is
    ``QuantileCritics.action_grad_forward`` (no weight gradients). ``ensemble_mlp()`` exposes
    (E, detached weights and biases) so that an explorer may run its whole step, critic
    included, as one compiled function (``OVDConfig.compile``)."""

    def __init__(self, critics: QuantileCritics) -> None:
        self.critics = critics

    def __call__(self, obs: Tensor, action: Tensor) -> Tensor:
        return self.critics.action_grad_forward(obs, action)

    def ensemble_mlp(self, obs: Tensor, action: Tensor) -> tuple[int, list[Tensor]]:
        """(E, detached weights then biases), after the same input check as ``__call__``."""
        self.critics._check_inputs(obs, action)
        return self.critics.n_critics, self.critics.detached_params()


class TanhGaussianActor(nn.Module):
    """pi(a|s) = tanh(N(mu(s), sigma(s)^2)), actions in [-1, 1]^A.

    ``forward(obs [B, O]) -> (pre_tanh_mean [B, A], std [B, A])``. log-std is clamped to
    [LOG_STD_MIN, LOG_STD_MAX] as in SAC's reference code.
    """

    def __init__(self, obs_dim: int, act_dim: int, hidden_sizes: tuple[int, ...],
                 generator: torch.Generator | None = None, init: str = "torch") -> None:
        super().__init__()
        self.obs_dim, self.act_dim = obs_dim, act_dim
        self.net = EnsembleMLP(1, obs_dim, hidden_sizes, 2 * act_dim, generator, init=init,
                               last_bound=RLKIT_POLICY_LAST)

    def forward(self, obs: Tensor) -> tuple[Tensor, Tensor]:
        if obs.dim() != 2 or obs.shape[1] != self.obs_dim:
            raise ValueError(f"actor expects obs [B, {self.obs_dim}]; got {tuple(obs.shape)}")
        out = self.net(obs)[0]
        mean, log_std = out.split(self.act_dim, dim=-1)
        log_std = log_std.clamp(LOG_STD_MIN, LOG_STD_MAX)
        return mean, log_std.exp()


def tanh_gaussian_sample(mean: Tensor, std: Tensor, noise: Tensor) -> tuple[Tensor, Tensor]:
    """Reparameterised a = tanh(mean + std * noise) and log pi(a|s) [B] (tanh-corrected).

    Uses the numerically stable log(1 - tanh(u)^2) = 2 (log 2 - u - softplus(-2u)).
    """
    u = mean + std * noise
    action = torch.tanh(u)
    log_prob = (-0.5 * noise.pow(2) - std.log() - 0.5 * math.log(2 * math.pi)).sum(-1)
    log_prob = log_prob - (2.0 * (math.log(2.0) - u - nn.functional.softplus(-2.0 * u))).sum(-1)
    return action, log_prob
