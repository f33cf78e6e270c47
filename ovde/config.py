"""Frozen, documented configuration for one training run.

Every field has the paper's value as its default (Table 4, Appendix D.2) or, where the paper
is silent, the choice recorded in ``docs/decisions.md``. Configs are plain frozen dataclasses:
``dataclasses.replace`` derives variants, ``to_dict``/``from_dict`` round-trip them through
YAML, and ``with_overrides`` applies ``key=value`` strings such as ``ovd.explore_step=0.01``.
"""

from __future__ import annotations

import dataclasses
import re
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from ovde import codec
from ovde.codec import (
    coerce,
    coerce_section,
    field_types,
    from_dict,
    merge_settings,
    section_from_dict,
    tuples_to_lists,
)
from ovde.errors import ConfigError
from ovde.fileio import atomic_write
from ovde.yamlio import load_yaml, parse_scalar, read_yaml_file

ZPi = Literal["gaussian", "quantile"]
OVDGradient = Literal["paper", "pdf", "full"]
VarFloor = Literal["relative", "absolute"]
KForm = Literal["eq17", "eq15"]
OVDStep = Literal["gradient", "trust_region"]


def _check(cond: bool, name: str, value: Any, why: str) -> None:
    if not cond:
        raise ConfigError(f"{name}={value!r}: {why}")


SEED_LIMIT = 2**32
"""Seeds are ints in [0, 2**32): the narrowest range of the seeding APIs a run reaches.
``numpy.random.SeedSequence`` (ovde's streams) and Gymnasium's ``reset(seed=...)`` take any
int >= 0 and refuse negatives; ``torch.Generator.manual_seed`` takes < 2**64; numpy's legacy
``np.random.seed`` (Stable-Baselines3's ``set_random_seed``, ``ovde.integrations.sb3``) takes
< 2**32 only (tests/test_reliability.py checks each library's limit)."""

_DEVICE = re.compile(r"cpu|cuda(:[0-9]+)?")


KEYS_BEFORE_OPTIONS: dict[str, Any] = {
    "ovd.var_floor": "absolute",
    "ovd.k_form": "eq15",
    "ovd.step": "gradient",
    "ovd.trust_radius": 0.5,
    "update_path": "eager",
}
"""Options added after ovde 0.1 (flattened keys), each with the value that gives the code's
behaviour before the option existed: a run's recorded config (config.yaml, a checkpoint)
that lacks the key was written then and ran with that value. The variance floor was absolute
and m sat inside the K-sample average (docs/explorers.md, "Scale"); the step was the gradient
step (its trust radius unused) and the update the eager one. ``var_floor`` and ``k_form``
differ from today's defaults; the others equal them. Read by ``ovde.trainer.checkpoint_config``
(a resumed run goes on as it ran) and ``ovde.analysis.collect.read_config`` (an old run is
grouped with the runs that ran as it did)."""

@dataclass(frozen=True)
class OVDConfig:
    """OVD-Explorer (Algorithm 1, Eqs. 10-17)."""

    explore_step: float = 0.05
    """alpha of Eq. 15/17: step size of the behaviour-mean shift (Table 4); 0 gives pi_E = pi_T."""
    beta: float = 3.2
    """beta of Eqs. 11 and 13: how many epistemic standard deviations the bounds move (Table 4)."""
    c: float = 0.5
    """C of Eq. 9 and of m = log(Phi / C) + 1 (Table 4, "normalization factor")."""
    z_pi: ZPi = "gaussian"
    """Form of Z^pi: "gaussian" (Eq. 13, OVDE_G) or "quantile" (Eq. 14, OVDE_Q)."""
    pessimistic: bool = True
    """True: Z^pi is the pessimistic estimate of Eq. 13/14. False: its mean-based variant, the
    OVDE(M) / "mean" ablation of Appendix E.4 and E.8."""
    k_samples: int = 1
    """K of Eq. 17. 1: z-bar is the mean of the optimistic distribution (Section 3.3). K > 1:
    reparameterised samples mu_zbar + sigma_aleatoric * eps."""
    ovd_gradient: OVDGradient = "paper"
    """Which gradient shifts the mean: "paper" (Eq. 17, m * dz/da), "pdf" (Eq. 22-23, with the
    pdf factor), "full" (autograd of the whole Eq. 9 objective, Z^pi also a function of a)."""
    phi_min: float = 1e-6
    """Phi is clamped to at least this before log(Phi / C) (numerical guard)."""
    var_eps: float = 1e-12
    """The variance floor's coefficient: each variance of Eqs. 11-12 gets ``var_eps *
    mean_ik Z_ik^2`` added before its square root (``var_floor = "relative"``), or ``var_eps``
    itself ("absolute"); a numerical guard for identical critics."""
    var_floor: VarFloor = "relative"
    """"relative": the floor scales with the critics' second moment, so that the "pdf" and
    "full" gradients and the trust-region step do not change when every return is scaled
    (docs/explorers.md, "Scale"). "absolute": ovde 0.1's fixed floor (with var_eps = 1e-6,
    a standard deviation of at least 1e-3 in return units, as studies 1-4 ran)."""
    k_form: KForm = "eq17"
    """With K > 1 z-bar samples: "eq17" takes m (and the pdf factor) once, at z-bar = mu_Zbar,
    outside the average over samples, as Eq. 17 prints it; "eq15" takes m_k at each sample,
    inside the average (the sample estimate of Eq. 15's expectation; ovde 0.1). K = 1: the
    same."""
    step: OVDStep = "gradient"
    """How the direction becomes a shift: "gradient", mu_E = mu_T + explore_step * g (Eq. 17,
    the paper's); "trust_region", mu_E = mu_T + trust_radius * Sigma_T g / ||g||_Sigma_T, a
    shift of ``trust_radius`` policy stds along g whatever the size of g (OAC's step applied to
    the OVD direction; ovde's own, not in the paper: docs/explorers.md)."""
    trust_radius: float = 0.5
    """The trust-region step's length in units of the policy's std (the shift's Sigma_T^-1
    norm); used only with ``step = "trust_region"``."""
    compile: bool = False
    """torch.compile the explorer's "paper" / "pdf" step (with the learner's critic: the critic
    at one state, Eqs. 10-15 and the gradient) into one call: about half the explorer's cost
    per env step on CPU, after a one-off compile of a few seconds per process; the same
    numbers up to float rounding (docs/benchmarks.md). No effect on "full". Needs a C++
    compiler (inductor)."""

    def validate(self) -> None:
        _check(isinstance(self.compile, bool), "ovd.compile", self.compile, "must be true or false")
        _check(self.explore_step >= 0, "ovd.explore_step", self.explore_step, "must be >= 0")
        _check(self.beta >= 0, "ovd.beta", self.beta, "must be >= 0")
        _check(self.c > 0, "ovd.c", self.c, "must be > 0")
        _check(self.z_pi in ("gaussian", "quantile"), "ovd.z_pi", self.z_pi,
               "must be 'gaussian' or 'quantile'")
        _check(self.ovd_gradient in ("paper", "pdf", "full"), "ovd.ovd_gradient",
               self.ovd_gradient, "must be 'paper', 'pdf' or 'full'")
        _check(self.k_samples >= 1, "ovd.k_samples", self.k_samples, "must be >= 1")
        _check(0 < self.phi_min < 1, "ovd.phi_min", self.phi_min, "must be in (0, 1)")
        _check(self.var_eps > 0, "ovd.var_eps", self.var_eps, "must be > 0")
        _check(self.var_floor in ("relative", "absolute"), "ovd.var_floor", self.var_floor,
               "must be 'relative' or 'absolute'")
        _check(self.k_form in ("eq17", "eq15"), "ovd.k_form", self.k_form,
               "must be 'eq17' or 'eq15'")
        _check(self.step in ("gradient", "trust_region"), "ovd.step", self.step,
               "must be 'gradient' or 'trust_region'")
        _check(self.trust_radius >= 0, "ovd.trust_radius", self.trust_radius, "must be >= 0")


@dataclass(frozen=True)
class OACConfig:
    """Optimistic Actor-Critic shift (Ciosek et al. 2019); on DSAC it is DOAC (Appendix D.2)."""

    beta_ub: float = 4.66
    """beta_UB: Q_UB = mean + beta_UB * std over the critics' expected values (OAC's code)."""
    delta: float = 23.53
    """delta: the shift has Sigma^-1 norm sqrt(2 * delta) (OAC's code)."""

    def validate(self) -> None:
        _check(self.beta_ub >= 0, "oac.beta_ub", self.beta_ub, "must be >= 0")
        _check(self.delta >= 0, "oac.delta", self.delta, "must be >= 0")


@dataclass(frozen=True)
class RNDConfig:
    """Random network distillation bonus (DSAC+RND, Appendix E.9)."""

    intrinsic_coef: float = 0.1
    """Weight of the normalised intrinsic reward added to the extrinsic reward."""
    hidden_sizes: tuple[int, ...] = (256, 256)
    """Hidden layers of the target and predictor networks."""
    embedding_dim: int = 64
    """Output size of the target and predictor networks."""
    lr: float = 3e-4
    """Adam learning rate of the predictor."""

    def validate(self) -> None:
        _check(self.intrinsic_coef >= 0, "rnd.intrinsic_coef", self.intrinsic_coef,
               "must be >= 0")
        _check(self.embedding_dim >= 1, "rnd.embedding_dim", self.embedding_dim, "must be >= 1")
        _check(self.lr > 0, "rnd.lr", self.lr, "must be > 0")
        _check(all(h >= 1 for h in self.hidden_sizes), "rnd.hidden_sizes", self.hidden_sizes,
               "every layer needs >= 1 unit")


@dataclass(frozen=True)
class Config:
    """One training run: algorithm, environment, learner, explorer and loop settings."""

    algo: str = "ovde_g"
    """Algorithm name from ``ovde.ALGORITHMS`` (docs/config.md, "Algorithms", lists them)."""
    env_id: str = "Pendulum-v1"
    """A Gymnasium id with a Box action space, e.g. ovde/GridChaos-v0 or Hopper-v5."""
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    """Keyword arguments for ``gymnasium.make`` (e.g. {"noise": "A"} for GridChaos)."""
    seed: int = 0
    """Seeds torch, the replay sampler, the action noise and the training and evaluation envs;
    an int in [0, 2**32) (``SEED_LIMIT``)."""
    total_steps: int = 100_000
    """Environment steps of training."""
    steps_per_epoch: int = 1000
    """Env steps between evaluations (Table 4: 1000 MuJoCo, 100 other tasks)."""
    learning_starts: int = 1000
    """Warm-up: this many first env steps act by ``warmup`` and no update happens before it
    (the paper's reference code: 10,000)."""
    warmup: Literal["uniform", "policy"] = "uniform"
    """Warm-up actions: "uniform" in [-1, 1]^A (SB3's practice), or "policy": sampled from the
    untrained pi_T, no explorer (OAC's and DSAC's code, rlkit's ``min_num_steps_before_training``
    collected with the policy)."""
    train_every: int = 1
    """Updates come in blocks: after every ``train_every`` env steps past the warm-up,
    ``train_every * updates_per_step`` updates. 1: after every step. The reference code and
    Algorithm 2 alternate a block of env steps with as many updates (1000 MuJoCo, the epoch)."""
    updates_per_step: int = 1
    """Gradient updates per env step once learning has started."""
    buffer_size: int = 1_000_000
    """Replay capacity (Table 4: 1e6 MuJoCo, 1e5 other tasks)."""
    batch_size: int = 256
    """Minibatch size (Table 4)."""
    gamma: float = 0.99
    """Discount (Table 4)."""
    tau: float = 5e-3
    """Polyak coefficient of the target critics and the target policy (Table 4)."""
    lr: float = 3e-4
    """Adam learning rate of actor, critics and temperature (Table 4)."""
    hidden_sizes: tuple[int, ...] = (256, 256)
    """Hidden layers of the actor and of each critic."""
    init: Literal["torch", "rlkit"] = "torch"
    """Weight init of actor and critics: "torch" (nn.Linear's default) or "rlkit" (the
    reference code's: hidden weights U(+-1/sqrt(layer width)), hidden biases 0.1, the last
    layer U(+-3e-3) for critics and U(+-1e-3) for the policy)."""
    n_critics: int = 2
    """Ensemble size E (the paper uses 2: clipped double-Q and Eqs. 11-14)."""
    n_quantiles: int = 20
    """N, quantiles per critic (Table 4). Fixed midpoints tau_i = (2i - 1) / (2N)."""
    kappa: float = 1.0
    """Threshold of the quantile Huber loss (Eq. 2)."""
    entropy_coef: float | str = "auto"
    """"auto": tuned to ``target_entropy`` (SAC v2); a float: a fixed temperature."""
    temperature_update: Literal["after_actor", "first"] = "after_actor"
    """When alpha is updated within an update: "after_actor" (the target and the actor loss use
    the alpha of the step before, then alpha is stepped with the actor), or "first" (alpha is
    stepped first on log pi of the actor's sample and the new value is used in the target and
    the actor loss, as OAC's and DSAC's code do; SB3 reads alpha before its step, like
    "after_actor")."""
    init_entropy_coef: float = 1.0
    """Starting temperature when ``entropy_coef="auto"``."""
    target_entropy: float | str = "auto"
    """"auto" means -|A|; a float sets it."""
    target_policy: bool = True
    """DSAC's Polyak-averaged target policy (Algorithm 2, line 19) samples a' in the target; False
    uses the online policy as SAC does."""
    eval_episodes: int = 5
    """Deterministic (tanh(mu_T)) evaluation episodes per epoch on a separately seeded env."""
    device: str = "cpu"
    """"cpu", "cuda" or "cuda:<index>"."""
    update_path: Literal["eager", "compiled"] = "eager"
    """SAC / DSAC's update: "eager" (the reference) or "compiled" (``ovde.learners.compiled``, one
    compiled function; float rounding apart the same numbers; docs/benchmarks.md)."""
    torch_threads: int = 0
    """torch.set_num_threads; 0 leaves torch's default."""
    deterministic: bool = False
    """torch.use_deterministic_algorithms(True): bit-identical reruns and resumes, at some
    speed cost on GPU (docs/runs.md)."""
    checkpoint_every: int = 10
    """Write a checkpoint every this many epochs (and always at the end); 0: not by epochs."""
    checkpoint_every_s: float = 300.0
    """Also write one at the end of an epoch when this many seconds of work have passed since
    the last, so a killed run loses at most about this much (0: not by time)."""
    keep_checkpoints: tuple[int, ...] = ()
    """Env steps at which a checkpoint is written and never deleted (listed in
    checkpoints/kept.json), so that ``ovde inspect RUN --checkpoint STEP`` can draw figures
    from that point of training (docs/inspect.md); each a multiple of ``steps_per_epoch`` (or
    ``total_steps``), written at the end of that epoch. ``[134900]`` is the paper's "epoch
    1249" of a ``paper-gridchaos`` run (10,000 warm-up steps, then 100-step training epochs)."""
    visit_window: int = 1000
    """State-visit counts (envs with a 2-D position) are also kept per window of this many env
    steps, so that ``ovde inspect RUN --figure visits --from N --to M`` can draw any stretch
    of training (Fig. 7a-c); stored sparsely, at most 8 bytes per visited cell per window
    (docs/inspect.md). 0: only the whole-run counts."""
    ovd: OVDConfig = field(default_factory=OVDConfig)
    oac: OACConfig = field(default_factory=OACConfig)
    rnd: RNDConfig = field(default_factory=RNDConfig)
    extensions: dict[str, Any] = field(default_factory=dict)
    """Settings of registered extensions that have no field of their own, by their config key
    (``{"my_explorer": {"scale": 2.0}}``; docs/extending.md); checked against the extension's
    config class when the run is built."""

    @property
    def epochs(self) -> int:
        """Training epochs: ``ceil(total_steps / steps_per_epoch)`` (the last may be shorter)."""
        return -(-self.total_steps // self.steps_per_epoch)

    def validate(self) -> Config:
        """Raise ConfigError naming the first bad setting; return self when all are good.
        (Each field's type was checked when the Config was built: ``__post_init__``.)"""
        from ovde.registry import ALGORITHMS

        _check(self.algo in ALGORITHMS, "algo", self.algo,
               f"unknown algorithm; choose one of {', '.join(sorted(ALGORITHMS))}")
        _check(0 <= self.seed < SEED_LIMIT, "seed", self.seed,
               "must be an int in [0, 2**32) (numpy's and Gymnasium's seeding refuse negatives)")
        _check(self.total_steps > 0, "total_steps", self.total_steps, "must be > 0")
        _check(self.steps_per_epoch > 0, "steps_per_epoch", self.steps_per_epoch, "must be > 0")
        _check(self.learning_starts >= 0, "learning_starts", self.learning_starts,
               "must be >= 0")
        _check(self.train_every >= 1, "train_every", self.train_every, "must be >= 1")
        _check(self.updates_per_step >= 0, "updates_per_step", self.updates_per_step,
               "must be >= 0")
        _check(self.buffer_size > 0, "buffer_size", self.buffer_size, "must be > 0")
        _check(self.batch_size > 0, "batch_size", self.batch_size, "must be > 0")
        _check(0 <= self.gamma <= 1, "gamma", self.gamma, "must be in [0, 1]")
        _check(0 < self.tau <= 1, "tau", self.tau, "must be in (0, 1]")
        _check(self.lr > 0, "lr", self.lr, "must be > 0")
        _check(len(self.hidden_sizes) >= 1 and all(h >= 1 for h in self.hidden_sizes),
               "hidden_sizes", self.hidden_sizes, "need >= 1 layer of >= 1 unit")
        _check(self.n_critics >= 2, "n_critics", self.n_critics, "must be >= 2")
        _check(self.n_quantiles >= 2, "n_quantiles", self.n_quantiles, "must be >= 2")
        _check(self.kappa > 0, "kappa", self.kappa, "must be > 0")
        if isinstance(self.entropy_coef, str):
            _check(self.entropy_coef == "auto", "entropy_coef", self.entropy_coef,
                   "must be 'auto' or a number >= 0")
        else:
            _check(self.entropy_coef >= 0, "entropy_coef", self.entropy_coef, "must be >= 0")
        _check(self.init_entropy_coef > 0, "init_entropy_coef", self.init_entropy_coef,
               "must be > 0")
        if isinstance(self.target_entropy, str):
            _check(self.target_entropy == "auto", "target_entropy", self.target_entropy,
                   "must be 'auto' or a number")
        _check(self.eval_episodes >= 0, "eval_episodes", self.eval_episodes, "must be >= 0")
        _check(_DEVICE.fullmatch(self.device) is not None, "device", self.device,
               "must be 'cpu', 'cuda' or 'cuda:<index>'")
        _check(self.torch_threads >= 0, "torch_threads", self.torch_threads, "must be >= 0")
        _check(self.checkpoint_every >= 0, "checkpoint_every", self.checkpoint_every,
               "must be >= 0")
        _check(self.checkpoint_every_s >= 0, "checkpoint_every_s", self.checkpoint_every_s,
               "must be >= 0")
        for step in self.keep_checkpoints:
            _check(0 < step <= self.total_steps and (step % self.steps_per_epoch == 0
                                                     or step == self.total_steps),
                   "keep_checkpoints", list(self.keep_checkpoints),
                   f"each step must be in 1..total_steps ({self.total_steps}) and a multiple of "
                   f"steps_per_epoch ({self.steps_per_epoch}) or total_steps; {step} is not")
        _check(self.visit_window >= 0, "visit_window", self.visit_window, "must be >= 0")
        for key in nested_sections():
            getattr(self, key).validate()
        self._check_together()
        return self

    def __post_init__(self) -> None:
        """Every field through ``_coerce`` by its real type, as ``from_dict`` and ``--set`` do:
        ``Config(hidden_sizes=[64, 64])`` holds the tuple (64, 64), ``Config(seed="3")`` is a
        ConfigError naming ``seed``. So the Python API, presets, config files and ``--set``
        share one path: coercion here, then ``validate``."""
        for name, typ in field_types(type(self)).items():
            value = getattr(self, name)
            if dataclasses.is_dataclass(typ):
                new = coerce_section(name, typ, value)  # type: ignore[arg-type]
            else:
                new = coerce(name, typ, value)
            if new is not value:
                object.__setattr__(self, name, new)
        from ovde.registry import ALGORITHMS  # a misspelt algo fails here, not inside train

        _check(self.algo in ALGORITHMS, "algo", self.algo,
               f"unknown algorithm; choose one of {', '.join(sorted(ALGORITHMS))}")

    def _check_together(self) -> None:
        """Settings that constrain each other (docs/runs.md, "Bad input"), checked after each
        alone is good. Errors: a batch larger than the replay can ever hold, and a run in
        which no update would ever happen (unless ``updates_per_step=0`` asks for that).
        Fine, by design: ``steps_per_epoch > total_steps`` (one shorter epoch), a
        ``checkpoint_every`` beyond the run's epochs or both cadences 0 (the final and the
        signal checkpoints only), ``learning_starts < batch_size`` (early batches repeat
        transitions: sampling is with replacement), ``eval_episodes=0`` (no evaluation:
        the eval columns are nan)."""
        capacity = min(self.buffer_size, self.total_steps)
        if self.batch_size > capacity:
            limit = (f"buffer_size={self.buffer_size}" if self.buffer_size <= self.total_steps
                     else f"total_steps={self.total_steps}")
            raise ConfigError(
                f"batch_size={self.batch_size} with {limit}: a batch is drawn from the replay, "
                f"which never holds more than min(buffer_size, total_steps) = {capacity} "
                "transitions; need batch_size <= that")
        if self.updates_per_step == 0:
            return
        first_block = self.learning_starts + self.train_every
        if self.learning_starts >= self.total_steps:
            raise ConfigError(
                f"learning_starts={self.learning_starts} with total_steps={self.total_steps}: "
                "no update would ever happen (updates begin after learning_starts env steps); "
                "need learning_starts < total_steps, or updates_per_step=0 for a run without "
                "learning")
        if first_block > self.total_steps:
            raise ConfigError(
                f"train_every={self.train_every} with learning_starts={self.learning_starts} "
                f"and total_steps={self.total_steps}: no update would ever happen (the first "
                f"block of updates comes after learning_starts + train_every = {first_block} "
                "env steps); need learning_starts + train_every <= total_steps, or "
                "updates_per_step=0 for a run without learning")

    # -- serialisation -------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        out = dataclasses.asdict(self)
        return tuples_to_lists(out)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Config:
        return from_dict(cls, data, prefix="")

    def with_overrides(self, overrides: dict[str, Any] | list[str]) -> Config:
        """Apply ``{"ovd.beta": 1.0}`` or ``["ovd.beta=1.0"]``; values parsed as YAML scalars.

        Unknown keys and values of the wrong type raise ConfigError naming the key. Below a
        mapping field (``env_kwargs``, ``extensions``) any key is accepted.
        """
        pairs: list[tuple[str, Any]] = []  # in order, a repeated key included
        if isinstance(overrides, list):
            for item in overrides:
                if "=" not in item:
                    raise ConfigError(f"--set {item!r}: expected key=value")
                key, raw = item.split("=", 1)
                pairs.append((key.strip(), parse_scalar(raw)))
        else:
            pairs = list(overrides.items())
        data = self.to_dict()
        for key, value in pairs:
            parts = key.split(".")
            node: Any = data
            cls: Any = Config
            for i, p in enumerate(parts):
                last = i == len(parts) - 1
                if cls is None:  # inside a free-form mapping (env_kwargs, extensions)
                    if last:
                        node[p] = value
                    else:
                        child = node.get(p)
                        if not isinstance(child, dict):
                            child = node[p] = {}
                        node = child
                    continue
                hints = field_types(cls)
                if p not in hints:
                    raise ConfigError(f"{key}={value!r}: unknown setting {key!r}; "
                                      "see docs/config.md")
                if last:
                    node[p] = value
                    continue
                if not isinstance(node[p], dict) and (dataclasses.is_dataclass(hints[p]) or
                                                      typing.get_origin(hints[p]) is dict):
                    raise ConfigError(f"{key}={value!r}: {'.'.join(parts[:i + 1])!r} was set to "
                                      f"{node[p]!r} before, not a mapping")
                if dataclasses.is_dataclass(hints[p]):
                    node, cls = node[p], hints[p]
                elif typing.get_origin(hints[p]) is dict:
                    node, cls = node[p], None
                else:
                    raise ConfigError(f"{key}={value!r}: {'.'.join(parts[:i + 1])!r} is not "
                                      "a group of settings")
        return Config.from_dict(data)

    def resolved(self) -> Config:
        """Validated, with the algorithm's defining settings applied (``ovde_q`` ->
        ``ovd.z_pi = "quantile"``, ``registry.AlgorithmSpec.overrides``)."""
        from ovde.registry import get_algorithm

        self.validate()
        spec = get_algorithm(self.algo)
        return self.with_overrides(dict(spec.overrides)) if spec.overrides else self


def nested_sections(cls: type | None = None) -> dict[str, type]:
    """``{field: config class}`` of the sections of ``cls`` (default ``Config``: ``ovd``,
    ``oac``, ``rnd``), from its annotations (``ovde.codec.nested_sections``)."""
    return codec.nested_sections(Config if cls is None else cls)


# -- config files ------------------------------------------------------------------------------
def config_yaml_text(config: Config, filename: str = "config.yaml") -> str:
    """The YAML text ``write_config_yaml`` writes: a header, then ``config.to_dict()``."""
    import yaml

    from ovde._version import __version__

    return (f"# ovde {__version__}: the resolved config of this run.\n"
            f"# Rerun: ovde train --config {filename} --run-dir NEW_DIR\n"
            + yaml.safe_dump(config.to_dict(), sort_keys=False))


def write_config_yaml(path: str | Path, config: Config) -> None:
    """The fully resolved config, written atomically (``ovde.fileio.atomic_write``);
    ``ovde train --config PATH --run-dir NEW`` reruns it."""
    p = Path(path)
    atomic_write(p, config_yaml_text(config, p.name))


def read_config_settings(path: str | Path) -> dict[str, Any]:
    """The settings a config file gives, as a nested mapping of only those keys (a partial
    file stays partial: it is laid over the preset key by key, docs/runs.md), checked: every
    key known, every value of its field's type; ConfigError naming the file otherwise."""
    p = Path(path)
    data = read_yaml_file(p)
    if data is None:
        return {}
    try:
        Config.from_dict(data)
    except ConfigError as exc:
        raise ConfigError(f"config file {p}: {exc}") from None
    return dict(data)


def load_config_yaml(path: str | Path) -> Config:
    """Read a config file written by ``write_config_yaml`` (or by hand); ConfigError if bad.

    Every problem is one ConfigError line that names the file: unreadable, not UTF-8, not
    valid YAML (with the line and column), over the bounds of ``load_yaml``, a key given twice
    in one mapping (YAML requires unique keys; PyYAML would silently keep the last), not a
    mapping, or a bad setting. Settings the file does not give take their defaults.
    """
    return Config.from_dict(read_config_settings(path))


__all__ = [
    "SEED_LIMIT", "Config", "ConfigError", "OACConfig", "OVDConfig", "RNDConfig",
    "config_yaml_text", "load_config_yaml", "load_yaml", "merge_settings", "nested_sections",
    "read_config_settings", "read_yaml_file", "section_from_dict", "write_config_yaml",
]
