"""The whole SAC / DSAC update as one compiled function (``Config.update_path = "compiled"``).

``ActorCriticLearner.update`` (the eager reference) runs about 260 aten operators per update,
each dispatched from Python; on a CPU at the networks' size the fixed per-operator cost is a
large share of the update (docs/benchmarks.md). Here the same computation is written as one
pure function of tensors -- critic target (Eqs. 3-4), critic loss (Eq. 2 or MSE) and its
gradient, Adam, actor and temperature losses (Eqs. 5-6, SAC v2) and their gradients, Adam,
the Polyak averages (Algorithm 2, lines 18-19) -- with ``torch.func.grad_and_value`` for the
gradients, and handed to ``torch.compile`` (inductor, static shapes, ``fullgraph=True``). The
function updates the learner's parameters, Adam moments and step counts in place, so the
learner's modules, optimisers and state dicts are the eager path's: checkpoints move freely
between the two paths.

What differs from the eager path, all within float rounding:
- the critic loss is ``learner.differentiable_critic_loss``: for DSAC the reference quantile
  Huber loss (``losses.quantile_huber_loss``, which inductor fuses itself) instead of the
  hand-differentiated ``fused_quantile_huber_loss``;
- Adam is written out (the formula of ``torch.optim.Adam``'s fused kernel, in the graph);
- inductor may reorder the float reductions.

The random draws stay outside the graph, on the learner's generator, in the eager path's
order, so both paths consume the same random stream (the noise of a' and of the actor's
reparameterised sample are inputs). ``tests/test_compiled_update.py`` pins the compiled path
to the eager one (metrics and weights after a few updates, to a stated tolerance) and exact
resume on the compiled path (bit-identical continuation from a checkpoint).
"""

from __future__ import annotations

import functools
import math
from typing import TYPE_CHECKING, Any

import torch
from torch import Tensor

from ovde import losses
from ovde.nets import LOG_STD_MAX, LOG_STD_MIN

if TYPE_CHECKING:
    from ovde.learners.base import ActorCriticLearner
    from ovde.replay import Batch


@functools.cache
def compiled_update_available() -> str | None:
    """None when this torch build can compile the update (``torch.compile`` and
    ``torch.func.grad_and_value`` exist and inductor has a C++ compiler); else the reason."""
    if not hasattr(torch, "compile") or not hasattr(torch, "func") \
            or not hasattr(torch.func, "grad_and_value"):
        return f"torch {torch.__version__} has no torch.compile / torch.func.grad_and_value"
    import shutil

    if not any(shutil.which(c) for c in ("g++", "c++", "clang++")):
        return "inductor needs a C++ compiler (g++ or clang++) on PATH"
    return None


def _mlp(x: Tensor, n_members: int, ws: list[Tensor], bs: list[Tensor]) -> Tensor:
    """``nets.EnsembleMLP.forward`` as a function of its weights: x [B, in] -> [E, B, out]."""
    h = x.unsqueeze(0).expand(n_members, -1, -1)
    last = len(ws) - 1
    for i, (w, b) in enumerate(zip(ws, bs, strict=True)):
        h = torch.baddbmm(b, h, w)
        if i < last:
            h = torch.relu(h)
    return h


def _critics(obs: Tensor, action: Tensor, n_critics: int, params: list[Tensor]) -> Tensor:
    """``nets.QuantileCritics.forward``: (obs [B, O], action [B, A]) -> [B, E, N]."""
    n = len(params) // 2
    x = torch.cat([obs, action], dim=-1)
    return _mlp(x, n_critics, params[:n], params[n:]).transpose(0, 1)


def _actor_sample(obs: Tensor, params: list[Tensor], act_dim: int,
                  noise: Tensor) -> tuple[Tensor, Tensor]:
    """``nets.TanhGaussianActor`` then ``nets.tanh_gaussian_sample``: (action [B, A],
    log pi [B])."""
    n = len(params) // 2
    out = _mlp(obs, 1, params[:n], params[n:])[0]
    mean, log_std = out.split(act_dim, dim=-1)
    std = log_std.clamp(LOG_STD_MIN, LOG_STD_MAX).exp()
    u = mean + std * noise
    action = torch.tanh(u)
    log_prob = (-0.5 * noise.pow(2) - std.log() - 0.5 * math.log(2 * math.pi)).sum(-1)
    log_prob = log_prob - (2.0 * (math.log(2.0) - u
                                  - torch.nn.functional.softplus(-2.0 * u))).sum(-1)
    return action, log_prob


def _adam_(params: list[Tensor], grads: list[Tensor], exp_avgs: list[Tensor],
           exp_avg_sqs: list[Tensor], steps: list[Tensor], lr: float, beta1: float,
           beta2: float, eps: float) -> None:
    """Adam in place (no weight decay, no amsgrad): the formula of ``torch.optim.Adam``'s
    fused kernel; ``steps`` are its scalar step counts."""
    for p, g, m, v, s in zip(params, grads, exp_avgs, exp_avg_sqs, steps, strict=True):
        s.add_(1.0)
        m.lerp_(g, 1.0 - beta1)
        v.mul_(beta2).addcmul_(g, g, value=1.0 - beta2)
        # The bias corrections in float64, as the fused kernel computes them (0-dim tensors:
        # the results keep the parameters' dtype).
        step = s.to(torch.float64)
        step_size = lr / (1.0 - beta1 ** step)
        denom = v.sqrt() / (1.0 - beta2 ** step).sqrt() + eps
        p.sub_(m / denom * step_size)


class CompiledUpdate:
    """``learner.update(batch)`` through one compiled function (see the module docstring).

    Built once per learner; the first call compiles (seconds to a minute on a CPU; inductor's
    cache makes later processes faster). ``compile_s`` is the wall time of the first call.
    """

    def __init__(self, learner: ActorCriticLearner) -> None:
        reason = compiled_update_available()
        if reason is not None:
            raise RuntimeError(f"update_path='compiled' is not available: {reason}")
        self.learner = learner
        cfg = learner.config
        self.first = learner.auto_entropy and cfg.temperature_update == "first"
        group = learner.critic_opt.param_groups[0]
        self.adam = (float(group["lr"]), *map(float, group["betas"]), float(group["eps"]))
        self._fn = torch.compile(self._step, fullgraph=True, dynamic=False)
        self.compile_s: float | None = None

    # -- the pure step -----------------------------------------------------------------------
    def _step(self, actor_p: list[Tensor], critic_p: list[Tensor], target_critic_p: list[Tensor],
              target_actor_p: list[Tensor], log_alpha: Tensor, opt_state: list[list[Tensor]],
              obs: Tensor, action: Tensor, reward: Tensor, next_obs: Tensor, terminated: Tensor,
              noise_next: Tensor, noise_pi: Tensor) -> dict[str, Tensor]:
        lrn = self.learner
        cfg = lrn.config
        e, act_dim = lrn.critics.n_critics, lrn.act_dim
        lr, beta1, beta2, eps = self.adam
        (am, av, a_s, cm, cv, c_s, tm, tv, t_s) = opt_state
        out: dict[str, Tensor] = {}
        auto = lrn.auto_entropy
        target_entropy = lrn.target_entropy

        def temperature(log_a: Tensor, log_prob: Tensor) -> Tensor:
            return losses.temperature_loss(log_a, log_prob, target_entropy)

        if self.first:
            # "first": sample at s, step alpha on its log pi, then use the new alpha.
            def t_loss_fn(log_a: Tensor) -> Tensor:
                _, lp = _actor_sample(obs, actor_p, act_dim, noise_pi)
                return temperature(log_a, lp)

            g_alpha, t_loss = torch.func.grad_and_value(t_loss_fn)(log_alpha)
            _adam_([log_alpha], [g_alpha], tm, tv, t_s, lr, beta1, beta2, eps)
            out["entropy_coef_loss"] = t_loss
        alpha = (log_alpha.exp()[0] if auto
                 else torch.tensor(lrn.fixed_entropy_coef, dtype=log_alpha.dtype))

        # Target (Eqs. 3-4).
        policy_p = target_actor_p if lrn.target_actor is not None else actor_p
        next_action, next_log_prob = _actor_sample(next_obs, policy_p, act_dim, noise_next)
        next_q = _critics(next_obs, next_action, e, target_critic_p)
        target = losses.soft_quantile_target(next_q, next_log_prob, reward, terminated,
                                             cfg.gamma, alpha)

        # Critics (Eq. 2 or MSE).
        def critic_loss_fn(params: list[Tensor]) -> tuple[Tensor, Tensor]:
            q = _critics(obs, action, e, params)
            return lrn.differentiable_critic_loss(q, target), q.detach().mean()

        c_grads, (critic_loss, q_mean) = torch.func.grad_and_value(
            critic_loss_fn, has_aux=True)(critic_p)
        _adam_(critic_p, c_grads, cm, cv, c_s, lr, beta1, beta2, eps)

        # Actor (Eqs. 5-6) with the updated, detached critics; temperature with it.
        detached_critics = [p.detach() for p in critic_p]

        def actor_loss_fn(params: list[Tensor], log_a: Tensor,
                          ) -> tuple[Tensor, tuple[Tensor, Tensor, Tensor]]:
            a, lp = _actor_sample(obs, params, act_dim, noise_pi)
            q_pi = _critics(obs, a, e, detached_critics)
            loss = losses.actor_loss(q_pi, lp, alpha.detach())
            t_loss = temperature(log_a, lp)
            total = loss + t_loss if (auto and not self.first) else loss
            return total, (loss, t_loss, -lp.detach().mean())

        (a_grads, g_alpha), (_, (actor_loss, t_loss, entropy)) = torch.func.grad_and_value(
            actor_loss_fn, argnums=(0, 1), has_aux=True)(actor_p, log_alpha)
        _adam_(actor_p, a_grads, am, av, a_s, lr, beta1, beta2, eps)
        if auto and not self.first:
            _adam_([log_alpha], [g_alpha], tm, tv, t_s, lr, beta1, beta2, eps)
            out["entropy_coef_loss"] = t_loss

        # Polyak averages (Algorithm 2, lines 18-19).
        torch._foreach_lerp_(target_critic_p, critic_p, cfg.tau)
        if lrn.target_actor is not None:
            torch._foreach_lerp_(target_actor_p, actor_p, cfg.tau)
        out.update({"critic_loss": critic_loss, "actor_loss": actor_loss, "entropy": entropy,
                    "q_mean": q_mean, "entropy_coef": alpha.detach()})
        return out

    # -- the call ----------------------------------------------------------------------------
    def __call__(self, batch: Batch) -> dict[str, Tensor]:
        lrn = self.learner
        g = lrn.generator
        shape = (batch.obs.shape[0], lrn.act_dim)
        # The eager path's draws, in its order: "first" samples the actor at s before a'.
        if self.first:
            noise_pi = torch.randn(shape, generator=g, device=lrn.device)
            noise_next = torch.randn(shape, generator=g, device=lrn.device)
        else:
            noise_next = torch.randn(shape, generator=g, device=lrn.device)
            noise_pi = torch.randn(shape, generator=g, device=lrn.device)
        actor_p = _detached(lrn.actor.parameters())
        critic_p = _detached(lrn.critics.parameters())
        target_critic_p = _detached(lrn.target_critics.parameters())
        target_actor_p = (_detached(lrn.target_actor.parameters())
                          if lrn.target_actor is not None else [])
        opt_state = [*_adam_state(lrn.actor_opt), *_adam_state(lrn.critic_opt),
                     *(_adam_state(lrn.entropy_opt, view=(1,)) if lrn.auto_entropy
                       else ([], [], []))]
        # As a [1] view: a 0-dim float64 input's gradient comes out zero from the compiled
        # graph (torch 2.13; tests/test_compiled_update.py would see it), a [1] one's does not.
        log_alpha = lrn.log_entropy_coef.detach().view(1)
        args = (actor_p, critic_p, target_critic_p, target_actor_p, log_alpha, opt_state,
                batch.obs, batch.action, batch.reward, batch.next_obs,
                batch.terminated.to(batch.reward.dtype), noise_next, noise_pi)
        if self.compile_s is None:
            import time

            t = time.perf_counter()
            out = self._fn(*args)
            self.compile_s = time.perf_counter() - t
            return out
        return self._fn(*args)


def _detached(params: Any) -> list[Tensor]:
    return [p.detach() for p in params]


def _adam_state(opt: torch.optim.Optimizer, view: tuple[int, ...] | None = None,
                ) -> tuple[list[Tensor], list[Tensor], list[Tensor]]:
    """(exp_avgs, exp_avg_sqs, steps) of a one-group Adam, creating the state as
    ``torch.optim.Adam`` does on its first step (zero moments, a float32 scalar step 0);
    ``view``: the moments as views of that shape (the temperature's [1])."""
    m, v, s = [], [], []
    for p in opt.param_groups[0]["params"]:
        state = opt.state[p]
        if not state:
            state["step"] = torch.tensor(0.0, dtype=torch.float32, device=p.device)
            state["exp_avg"] = torch.zeros_like(p, memory_format=torch.preserve_format)
            state["exp_avg_sq"] = torch.zeros_like(p, memory_format=torch.preserve_format)
        m.append(state["exp_avg"] if view is None else state["exp_avg"].view(view))
        v.append(state["exp_avg_sq"] if view is None else state["exp_avg_sq"].view(view))
        s.append(state["step"])
    return m, v, s

