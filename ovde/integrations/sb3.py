"""OVD-Explorer and DOAC inside Stable-Baselines3: TQC and SAC that act with pi_E.

``OVDTQC`` is sb3-contrib's TQC and ``OACSAC`` is SB3's SAC, except for one method:
``_sample_action``, which SB3 calls once per ``VecEnv`` step of ``collect_rollouts``. After
``learning_starts`` it draws the behaviour action of Eqs. 15-17 (OVD-Explorer) or of DOAC
(Appendix D.2),

    a = tanh(mu_E + sigma_T * eps),   mu_E = explorer(s, mu_T, sigma_T, the online critics),

with ``mu_T`` and ``log sigma_T`` from the actor's ``get_action_dist_params`` (the pre-tanh
mean of SB3's squashed Gaussian) and ``eps`` from the model's own seeded ``torch.Generator``
(Sigma_E = Sigma_T, Eq. 16). Training, ``predict`` (the target policy pi_T), evaluation,
``save``/``load``, callbacks, ``VecEnv``s of several envs, ``learning_starts`` and the
warm-up stay SB3's. SB3 has no acting hook that sees the state (``ActionNoise`` adds
state-free noise), so the subclass is the smallest change that lets the explorer act.

Action scaling: SB3 policies act in [-1, 1]^A, the replay buffer stores those actions and
the critics are trained on them; SB3 maps them to the env's Box outside the policy. From the
critics' point of view ``action_scale = 1`` and ``action_bias = 0``, which is what the
explorer is called with.

With ``explore_step = 0`` (ovd) or ``delta = 0`` (oac) the explorer is off and the model acts
through SB3's own ``_sample_action``, so it collects exactly what TQC (SAC) collects for the
same seed. The quantile convention (TQC's fractions and truncation, Eqs. 10-14) is in
docs/sb3.md.
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
import torch
from gymnasium import spaces
from torch import Tensor

from ovde.config import OACConfig, OVDConfig

try:
    from sb3_contrib import TQC
    from stable_baselines3 import SAC
    from stable_baselines3.common.noise import ActionNoise
except ImportError as exc:  # pragma: no cover - exercised only without the extra
    raise ImportError(
        "ovde.integrations.sb3 needs stable-baselines3 and sb3-contrib: "
        "pip install 'ovde[sb3]'") from exc

if TYPE_CHECKING:
    from ovde.explorers.base import ExploreOutput


LOG_PREFIX = "explore/"
"""Logger key prefix of the explorer's diagnostics (``explore/sigma_epistemic``, ...)."""

_SEED_STREAM = 0x0DE5B3
"""Mixed with the model's seed (``numpy.random.SeedSequence``) to seed the behaviour
generator: a stream of its own, not the global torch stream that SB3 seeds with ``seed``."""


def explorer_config_class(explorer: str) -> type[Any]:
    """The config class ``explorer`` was registered with (``register_explorer(...,
    config_cls=...)``); ValueError listing the explorers that have one otherwise."""
    from ovde.registry import components

    classes = {name: e.config_cls for name, e in components("explorer").items()
               if e.config_cls is not None}
    if explorer not in classes:
        raise ValueError(f"explorer={explorer!r}: unknown; choose one of "
                         f"{', '.join(sorted(classes))}")
    return classes[explorer]  # type: ignore[return-value]


def build_explorer_config(explorer: str,
                          config: OVDConfig | OACConfig | dict[str, Any] | None
                          ) -> OVDConfig | OACConfig:
    """The validated config of ``explorer``: the object itself, its defaults for None, or a
    dict of its fields (ints accepted for floats). One-line ValueError otherwise."""
    cls = explorer_config_class(explorer)
    if config is None:
        config = cls()
    elif isinstance(config, dict):
        defaults = {f.name: f.default for f in dataclasses.fields(cls)}
        kwargs: dict[str, Any] = {}
        for key, value in config.items():
            if key not in defaults:
                raise ValueError(f"explorer_config[{key!r}]={value!r}: unknown setting of "
                                 f"{cls.__name__}; known: {', '.join(defaults)}")
            default = defaults[key]
            if isinstance(default, float) and isinstance(value, int) \
                    and not isinstance(value, bool):
                value = float(value)
            if type(value) is not type(default):
                raise ValueError(f"explorer_config[{key!r}]={value!r}: expected "
                                 f"{type(default).__name__}")
            kwargs[key] = value
        config = cls(**kwargs)
    elif not isinstance(config, cls):
        raise ValueError(f"explorer_config={type(config).__name__}: explorer={explorer!r} "
                         f"takes an {cls.__name__} or a dict of its fields")
    config.validate()  # type: ignore[union-attr]  # an instance of cls by now
    return config  # type: ignore[return-value]


class BehaviourPolicyMixin:
    """Acting with pi_E inside an SB3 off-policy algorithm (the base must come after it).

    Attributes saved with the model: ``explorer`` ("ovd" or "oac") and ``explorer_kwargs``
    (the config's fields as a dict, JSON in the zip), and the behaviour generator's state.
    """

    explorer_names: ClassVar[tuple[str, ...]] = ("ovd", "oac")
    """Explorers this algorithm accepts."""

    # Set by the SB3 base class.
    seed: int | None
    device: torch.device
    num_timesteps: int
    use_sde: bool
    observation_space: spaces.Space
    policy: Any
    actor: Any
    critic: Any
    logger: Any

    def __init__(self, policy: Any, env: Any, *args: Any, explorer: str | None = None,
                 explorer_config: OVDConfig | OACConfig | dict[str, Any] | None = None,
                 _init_setup_model: bool = True, **kwargs: Any) -> None:
        """The SB3 base's arguments unchanged, plus ``explorer`` (default: the first of
        ``explorer_names``) and ``explorer_config``; the model is set up after the explorer
        is known, so ``_setup_model`` can check both."""
        super().__init__(policy, env, *args, _init_setup_model=False,  # type: ignore[call-arg]
                         **kwargs)
        self._init_explorer(explorer if explorer is not None else self.explorer_names[0],
                            explorer_config)
        if _init_setup_model:
            self._setup_model()  # type: ignore[attr-defined]

    def _init_explorer(self, explorer: str,
                       config: OVDConfig | OACConfig | dict[str, Any] | None) -> None:
        if explorer not in self.explorer_names:
            raise ValueError(f"explorer={explorer!r}: {type(self).__name__} accepts "
                             f"{', '.join(self.explorer_names)}")
        self.explorer = explorer
        self.explorer_kwargs = dataclasses.asdict(build_explorer_config(explorer, config))

    # -- the explorer ---------------------------------------------------------------------
    @property
    def explorer_config(self) -> OVDConfig | OACConfig:
        """The explorer's config, built from ``explorer_kwargs`` when the model is set up."""
        return self._explorer_config

    @property
    def explorer_active(self) -> bool:
        """False when explore_step = 0 (ovd) or delta = 0 (oac): then pi_E = pi_T and the model
        acts through SB3's own ``_sample_action``."""
        cfg = self._explorer_config
        return (cfg.explore_step if isinstance(cfg, OVDConfig) else cfg.delta) > 0

    @property
    def behaviour_generator(self) -> torch.Generator:
        """The generator of eps (and of OVD's z-bar samples for K > 1), on the model's device."""
        return self._behaviour_generator

    def _critic_fn(self) -> Callable[[Tensor, Tensor], Tensor]:
        """The online critics as ``(obs [B, O], action [B, A]) -> quantiles [B, E, N]``."""
        raise NotImplementedError

    def behaviour_mean(self, observation: np.ndarray | Tensor) -> ExploreOutput:
        """mu_E (pre-tanh, [B, A]) and the diagnostics at a batch of observations [B, O] (a
        single [O] is taken as B = 1), from the actor's mu_T, sigma_T and the online critics.
        For K > 1 (ovd) it draws z-bar samples from ``behaviour_generator``."""
        obs_t, _ = self.policy.obs_to_tensor(observation)
        mean, std = self._target_policy(obs_t)
        return self._explore(obs_t, mean, std)

    def _target_policy(self, obs_t: Tensor) -> tuple[Tensor, Tensor]:
        """mu_T (pre-tanh) and sigma_T = exp(log_std) of the actor's squashed Gaussian."""
        with torch.no_grad():
            mean, log_std, _ = self.actor.get_action_dist_params(obs_t)
        return mean, log_std.exp()

    def _explore(self, obs_t: Tensor, mean: Tensor, std: Tensor) -> ExploreOutput:
        return self._explorer.behaviour_mean(  # type: ignore[no-any-return]
            obs_t, mean, std, self._critic_fn())

    def _build_explorer(self) -> Any:
        """The explorer object its registration builds, with this model's settings and
        behaviour generator; action scale 1 and bias 0, the defaults, since the critics are
        trained on SB3's [-1, 1] actions (module docstring)."""
        from ovde.registry import BuildContext, get_component

        space = self.observation_space
        ctx = BuildContext(None, int(space.shape[0]),  # type: ignore[index]
                           int(self.policy.action_space.shape[0]), str(self.device),
                           self._behaviour_generator)
        return get_component("explorer", self.explorer).factory(self._explorer_config, ctx)

    def behaviour_action(self, observation: np.ndarray) -> tuple[np.ndarray, ExploreOutput]:
        """One draw of pi_E at a batch of observations [B, O]: the action in the env's units
        (as ``predict`` returns it) and the explorer's output. Consumes
        ``behaviour_generator``; this is what the rollouts act with after learning_starts."""
        obs_t, _ = self.policy.obs_to_tensor(observation)
        mean, std = self._target_policy(obs_t)
        out = self._explore(obs_t, mean, std)
        gen = self._behaviour_generator
        eps = torch.randn(mean.shape, generator=gen, dtype=mean.dtype,
                          device=gen.device).to(mean.device)
        with torch.no_grad():
            squashed = torch.tanh(out.mean + std * eps)  # Eq. 16: Sigma_E = Sigma_T
        actions = squashed.cpu().numpy().reshape((-1, *self.policy.action_space.shape))
        return self.policy.unscale_action(actions), out

    # -- SB3 hooks ------------------------------------------------------------------------
    def _sample_action(self, learning_starts: int, action_noise: ActionNoise | None = None,
                       n_envs: int = 1) -> tuple[np.ndarray, np.ndarray]:
        """SB3's ``OffPolicyAlgorithm._sample_action`` with pi_E in place of
        ``predict(obs, deterministic=False)``; the warm-up, the [-1, 1] buffer action and
        ``action_noise`` are handled as SB3 does."""
        if not self.explorer_active or self.num_timesteps < learning_starts:
            return super()._sample_action(  # type: ignore[misc]
                learning_starts, action_noise, n_envs)
        unscaled_action, out = self.behaviour_action(self._last_obs)  # type: ignore[attr-defined]
        self._record_diagnostics(out.diagnostics)
        scaled_action = self.policy.scale_action(unscaled_action)
        if action_noise is not None:
            scaled_action = np.clip(scaled_action + action_noise(), -1, 1)
        buffer_action = scaled_action
        action = self.policy.unscale_action(scaled_action)
        return action, buffer_action

    def _record_diagnostics(self, diagnostics: dict[str, Tensor]) -> None:
        """Each diagnostic's mean over the step's envs, averaged over the steps since the last
        dump (``logger.record_mean``; OVD's ``frac_m_negative`` is the share of states with
        m < 0)."""
        if not diagnostics:
            return
        items = dict(diagnostics)
        values = torch.stack([v.mean() for v in items.values()]).tolist()  # one device sync
        for key, value in zip(items, values, strict=True):
            self.logger.record_mean(LOG_PREFIX + key, value)

    def _setup_model(self) -> None:
        self._explorer_config = build_explorer_config(self.explorer, self.explorer_kwargs)
        self._behaviour_generator = torch.Generator(device=self.device)
        self._seed_behaviour_generator(self.seed)
        super()._setup_model()  # type: ignore[misc]  # calls set_random_seed(self.seed)
        self._check_setup()
        self._explorer = self._build_explorer()
        saved = self.__dict__.pop("_behaviour_generator_state", None)
        if saved is not None:  # SB3's load sets the saved attributes before _setup_model
            if saved["device"] == self._behaviour_generator.device.type:
                self._behaviour_generator.set_state(
                    torch.frombuffer(bytearray(saved["state"]), dtype=torch.uint8))
            else:
                warnings.warn(
                    f"behaviour generator saved on {saved['device']!r}, loaded on "
                    f"{self._behaviour_generator.device.type!r}: reseeded from seed={self.seed}",
                    stacklevel=2)

    def _check_setup(self) -> None:
        space = self.observation_space
        if not isinstance(space, spaces.Box) or len(space.shape) != 1:
            raise ValueError(f"observation_space={space}: {type(self).__name__} needs a 1-D Box "
                             "(the explorers take obs [B, O])")
        if self.explorer_active and self.use_sde:
            raise ValueError("use_sde=True: the explorers shift the mean of SB3's squashed "
                             "Gaussian; gSDE's noise is not Gaussian around mu_T")
        n_critics = self.critic.n_critics
        if self.explorer_active and n_critics < 2:
            raise ValueError(f"n_critics={n_critics}: the epistemic uncertainty (Eq. 11, DOAC's "
                             "std) is a spread over critics; needs >= 2")

    def set_random_seed(self, seed: int | None = None) -> None:
        """SB3's seeding, and the behaviour generator reseeded from ``seed`` (not None)."""
        super().set_random_seed(seed)  # type: ignore[misc]
        if seed is not None:
            self._seed_behaviour_generator(seed)

    def _seed_behaviour_generator(self, seed: int | None) -> None:
        """seed None: fresh OS entropy, as SB3 leaves an unseeded model unseeded."""
        seq = np.random.SeedSequence(None if seed is None else [seed, _SEED_STREAM])
        self._behaviour_generator.manual_seed(int(seq.generate_state(1, np.uint64)[0] >> 1))

    def save(self, path: Any, exclude: Any = None, include: Any = None) -> None:
        """SB3's ``save``, with the behaviour generator's state in the saved data."""
        gen = self._behaviour_generator
        self._behaviour_generator_state = {"device": gen.device.type,
                                           "state": gen.get_state().numpy().tobytes()}
        try:
            super().save(path, exclude=exclude, include=include)  # type: ignore[misc]
        finally:
            del self._behaviour_generator_state

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(),  # type: ignore[misc]
                "_behaviour_generator", "_explorer_config", "_explorer"]


class OVDTQC(BehaviourPolicyMixin, TQC):
    """sb3-contrib's TQC acting with the OVD-Explorer (``explorer="ovd"``, Eqs. 10-17) or
    DOAC (``explorer="oac"``, Appendix D.2) behaviour policy in its rollouts.

    Every TQC argument is accepted unchanged; in addition:

    Args:
        explorer: "ovd" or "oac".
        explorer_config: an ``OVDConfig`` (ovd) or ``OACConfig`` (oac), a dict of its fields,
            or None for its defaults (the paper's values). Saved with the model.

    The explorer reads the online critics' N quantiles each (``policy_kwargs`` ``n_quantiles``,
    ``n_critics``); TQC's ``top_quantiles_to_drop_per_net`` acts on the target only.
    """

    explorer_names = ("ovd", "oac")

    def _critic_fn(self) -> Callable[[Tensor, Tensor], Tensor]:
        return self.critic  # TQC's Critic returns [B, n_critics, n_quantiles]

    def _check_setup(self) -> None:
        super()._check_setup()
        n = self.critic.n_quantiles
        if self.explorer == "ovd" and self.explorer_active and n < 2:
            raise ValueError(f"n_quantiles={n}: the aleatoric variance (Eq. 12) is a variance "
                             "over quantiles; needs >= 2")


class OACSAC(BehaviourPolicyMixin, SAC):
    """SB3's SAC acting with OAC's behaviour policy (Ciosek et al. 2019): the DOAC shift on
    scalar critics, read as N = 1 quantile each (``Q_k = Z_1k``).

    Every SAC argument is accepted unchanged; in addition ``explorer="oac"`` (the only one:
    OVD-Explorer needs quantile critics, use ``OVDTQC``) and ``explorer_config``, an
    ``OACConfig``, a dict of its fields or None.
    """

    explorer_names = ("oac",)

    def _critic_fn(self) -> Callable[[Tensor, Tensor], Tensor]:
        critic = self.critic

        def scalar_critics(obs: Tensor, action: Tensor) -> Tensor:
            return torch.stack(critic(obs, action), dim=1)  # E x [B, 1] -> [B, E, 1]

        return scalar_critics


__all__ = ["LOG_PREFIX", "BehaviourPolicyMixin", "OACSAC", "OVDTQC", "build_explorer_config",
           "explorer_config_class"]
