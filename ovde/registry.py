"""Registries of learners, explorers and named algorithms: one entry each, extension by
registration (docs/extending.md).

An algorithm is a learner plus an explorer (docs/architecture.md). Each learner and explorer
module registers its class next to the class, with the factory that builds it for a run, the
config class of its settings and the key those settings live under (``Config.ovd``,
``Config.oac``, ... or, for an extension without a field of its own, ``Config.extensions``).
Named algorithms are data: a learner name, an explorer name and the settings that define the
algorithm.

This module imports neither torch nor the component modules: the built-in learners and
explorers are imported (and so registered) the first time a component is looked up, so
``import ovde``, ``ovde --help`` and the CLI's choices stay fast. Algorithm names are
registered here, as data, for the same reason.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

Kind = Literal["learner", "explorer"]

BUILTIN_MODULES: dict[Kind, tuple[str, ...]] = {
    "learner": ("ovde.learners.sac", "ovde.learners.dsac"),
    "explorer": ("ovde.explorers.sampling", "ovde.explorers.rnd", "ovde.explorers.ovd",
                 "ovde.explorers.oac"),
}
"""The modules whose import registers the built-in components; their order is the order of
their declared metrics columns (``ovde.metrics``)."""


@dataclass(frozen=True)
class BuildContext:
    """What a factory gets besides its settings: the run's dimensions, device and stream."""

    config: Any
    """The whole resolved ``ovde.Config`` of the run."""
    obs_dim: int
    act_dim: int
    device: str
    generator: Any
    """The component's own ``torch.Generator`` (network init and update noise for the
    learner, explorer samples for the explorer)."""


@dataclass(frozen=True)
class ComponentEntry:
    """One registered learner or explorer."""

    kind: Kind
    name: str
    factory: Callable[[Any, BuildContext], Any]
    """``factory(settings, ctx)`` builds the component for a run. ``settings`` is the run's
    section of the config (``config.<config_key>``, an instance of ``config_cls``), or the
    whole Config when ``config_key`` is None."""
    config_key: str | None = None
    """Where the component's settings live: a field of ``Config`` (``"ovd"``) or a key of
    ``Config.extensions``; None: it reads the whole Config (the learners do)."""
    config_cls: type | None = None
    """The frozen dataclass of its settings (with a ``validate()`` method), if it has one."""
    description: str = ""
    columns: tuple[str, ...] = ()
    """The metrics.csv columns it records (from ``update`` or its diagnostics), placed after
    the loop's own in every run's metrics (``ovde.metrics``); ``nan`` in runs without it."""
    inspect: Callable[[Any, Any, Any], dict[str, Any]] | None = None
    """An explorer's inspection hook for ``ovde inspect`` (docs/inspect.md):
    ``inspect(quantiles [B, E, N], settings, noise [B, K] or None) -> {column: [B] tensor}``,
    what the explorer reads from the critics at each (state, action). None: not inspectable."""


@dataclass(frozen=True)
class AlgorithmSpec:
    """How a named algorithm is put together."""

    name: str
    learner: str
    explorer: str
    overrides: tuple[tuple[str, object], ...] = ()
    """Settings that define the algorithm, as dotted keys (``("ovd.z_pi", "quantile")``);
    they win over the config."""
    description: str = ""


PLUGIN_GROUP = "ovde.plugins"
"""The entry-point group of extension packages (docs/extending.md, "A plugin package"): each
entry point names a module whose import registers the package's algorithms, learners,
explorers and envs, or a function that does so when called."""

_plugins_loaded = False


def load_plugins() -> list[str]:
    """Import (or call) every ``ovde.plugins`` entry point once per process; the names of
    those loaded. A plugin that fails to load is a warning naming it, not an error: the
    other algorithms stay usable. Called the first time anything consults the registry
    (``ALGORITHMS``, a component lookup), so ``import ovde`` stays fast and the CLI, the
    Trainer and the analysis all see the plugins' names."""
    global _plugins_loaded
    if _plugins_loaded:
        return []
    _plugins_loaded = True  # first: a plugin that consults the registry does not recurse
    from importlib.metadata import entry_points

    loaded = []
    for ep in sorted(entry_points(group=PLUGIN_GROUP), key=lambda e: e.name):
        try:
            obj = ep.load()
            if callable(obj):
                obj()
        except Exception as exc:  # noqa: BLE001 - a broken plugin must not break ovde
            import warnings

            from ovde.errors import one_line

            warnings.warn(f"ovde plugin {ep.name!r} ({ep.value}) failed to load: "
                          f"{one_line(exc)}", stacklevel=2)
            continue
        loaded.append(ep.name)
    return loaded


class _AlgorithmTable(dict[str, "AlgorithmSpec"]):
    """``ALGORITHMS``: a dict that loads the plugins (``load_plugins``) before it is read."""

    def __getitem__(self, name: str) -> AlgorithmSpec:
        load_plugins()
        return super().__getitem__(name)

    def __contains__(self, name: object) -> bool:
        load_plugins()
        return super().__contains__(name)

    def __iter__(self):  # type: ignore[no-untyped-def]
        load_plugins()
        return super().__iter__()

    def __len__(self) -> int:
        load_plugins()
        return super().__len__()

    def get(self, name: str, default: Any = None) -> Any:  # type: ignore[override]
        load_plugins()
        return super().get(name, default)

    def keys(self):  # type: ignore[no-untyped-def]
        load_plugins()
        return super().keys()

    def values(self):  # type: ignore[no-untyped-def]
        load_plugins()
        return super().values()

    def items(self):  # type: ignore[no-untyped-def]
        load_plugins()
        return super().items()


_COMPONENTS: dict[Kind, dict[str, ComponentEntry]] = {"learner": {}, "explorer": {}}
_LOADED: set[Kind] = set()
ALGORITHMS: dict[str, AlgorithmSpec] = _AlgorithmTable()
"""Every named algorithm, by name (``ovde.ALGORITHMS``), the plugins' included."""


def _load_builtins(kind: Kind) -> None:
    if kind not in _LOADED:
        _LOADED.add(kind)
        for module in BUILTIN_MODULES[kind]:
            importlib.import_module(module)
    load_plugins()


def _register(kind: Kind, name: str, factory: Callable[[Any, BuildContext], Any],
              config_key: str | None, config_cls: type | None, description: str,
              columns: tuple[str, ...] = (), inspect: Callable[..., Any] | None = None
              ) -> ComponentEntry:
    if not name or not isinstance(name, str):
        raise ValueError(f"a {kind} needs a non-empty name; got {name!r}")
    old = _COMPONENTS[kind].get(name)
    entry = ComponentEntry(kind, name, factory, config_key, config_cls, description,
                           tuple(columns), inspect)
    if old is not None and old != entry:
        raise ValueError(f"{kind} {name!r} is already registered ({old.factory!r})")
    _COMPONENTS[kind][name] = entry
    return entry


def register_learner(name: str, factory: Callable[[Any, BuildContext], Any], *,
                     config_key: str | None = None, config_cls: type | None = None,
                     description: str = "", columns: tuple[str, ...] = ()
                     ) -> ComponentEntry:
    """Register a learner: ``factory(settings, ctx)`` returns an object following the
    ``ovde.learners.protocol.Learner`` protocol (``ovde.learners.base.ActorCriticLearner``
    is one; nothing needs to subclass it). ``columns``: the metrics its ``update`` returns
    that should be fixed metrics.csv columns."""
    return _register("learner", name, factory, config_key, config_cls, description, columns)


def register_explorer(name: str, factory: Callable[[Any, BuildContext], Any], *,
                      config_key: str | None = None, config_cls: type | None = None,
                      description: str = "", columns: tuple[str, ...] = (),
                      inspect: Callable[[Any, Any, Any], dict[str, Any]] | None = None
                      ) -> ComponentEntry:
    """Register an explorer: ``factory(settings, ctx)`` returns an object following the
    ``ovde.explorers.base.Explorer`` protocol. ``columns``: the diagnostics it reports that
    should be fixed metrics.csv columns. ``inspect``: its inspection hook (see
    ``ComponentEntry.inspect``), which makes it part of ``ovde inspect``'s figures."""
    return _register("explorer", name, factory, config_key, config_cls, description, columns,
                     inspect)


def register_algorithm(name: str, learner: str, explorer: str,
                       overrides: dict[str, object] | None = None,
                       description: str = "") -> AlgorithmSpec:
    """Name a learner + explorer pair (and the settings that define it) as an algorithm.

    The learner and explorer names are checked when a run is built (looking them up here
    would import torch)."""
    spec = AlgorithmSpec(name, learner, explorer, tuple((overrides or {}).items()), description)
    old = dict.get(ALGORITHMS, name)  # not ALGORITHMS.get: registering loads no plugin
    if old is not None and old != spec:
        raise ValueError(f"algorithm {name!r} is already registered as {old}")
    ALGORITHMS[name] = spec
    return spec


def unregister(kind: Kind | Literal["algorithm"], name: str) -> None:
    """Remove an entry (for tests and notebooks that redefine a component)."""
    if kind == "algorithm":
        ALGORITHMS.pop(name, None)
    else:
        _COMPONENTS[kind].pop(name, None)


def _unknown(what: str, name: object, known: list[str]) -> ValueError:
    return ValueError(f"unknown {what} {name!r}; choose one of {', '.join(sorted(known))}")


def get_component(kind: Kind, name: str) -> ComponentEntry:
    """The entry of ``name``; ValueError listing the known names otherwise."""
    _load_builtins(kind)
    try:
        return _COMPONENTS[kind][name]
    except KeyError:
        raise _unknown(kind, name, list(_COMPONENTS[kind])) from None


def components(kind: Kind) -> dict[str, ComponentEntry]:
    """Every registered ``kind``, by name (imports the built-in modules)."""
    _load_builtins(kind)
    return dict(_COMPONENTS[kind])


def component_columns() -> tuple[str, ...]:
    """Every registered learner's and then explorer's declared ``columns``, repeats dropped:
    the built-in components in the order of ``BUILTIN_MODULES``, then the others in
    registration order (imports the built-in modules)."""
    out: list[str] = []
    for kind in ("learner", "explorer"):
        builtin = BUILTIN_MODULES[kind]  # type: ignore[index]
        entries = list(components(kind).values())  # type: ignore[arg-type]

        def rank(e: ComponentEntry, builtin: tuple[str, ...] = builtin) -> int:
            module = getattr(e.factory, "__module__", "")
            return builtin.index(module) if module in builtin else len(builtin)

        for e in sorted(entries, key=rank):  # stable: extensions keep registration order
            for c in e.columns:
                if c not in out:
                    out.append(c)
    return tuple(out)


def get_algorithm(name: str) -> AlgorithmSpec:
    """The spec of ``name``; ValueError listing the known names otherwise."""
    try:
        return ALGORITHMS[name]
    except KeyError:
        raise _unknown("algorithm", name, list(ALGORITHMS)) from None


# The paper's algorithms (README, "What is inside").
register_algorithm("sac", "sac", "sampling", description="SAC: twin scalar critics")
register_algorithm("dsac", "dsac", "sampling", description="DSAC: twin quantile critics")
register_algorithm("doac", "dsac", "oac", description="DOAC: OAC's shift on DSAC")
register_algorithm("ovde_g", "dsac", "ovd", {"ovd.z_pi": "gaussian", "ovd.pessimistic": True},
                   "OVD-Explorer, Gaussian Z^pi (Eq. 13)")
register_algorithm("ovde_q", "dsac", "ovd", {"ovd.z_pi": "quantile", "ovd.pessimistic": True},
                   "OVD-Explorer, quantile Z^pi (Eq. 14)")
register_algorithm("ovde_g_full", "dsac", "ovd",
                   {"ovd.z_pi": "gaussian", "ovd.pessimistic": True, "ovd.ovd_gradient": "full"},
                   "OVD-Explorer, Gaussian Z^pi, the full gradient of Eq. 9 instead of Eq. 17")
register_algorithm("ovde_g_mean", "dsac", "ovd",
                   {"ovd.z_pi": "gaussian", "ovd.pessimistic": False},
                   "OVDE_G(mean) / OVDE(M) ablation (Appendix E.4, E.8)")
register_algorithm("ovde_q_mean", "dsac", "ovd",
                   {"ovd.z_pi": "quantile", "ovd.pessimistic": False},
                   "OVDE_Q(mean) ablation (Appendix E.8)")
register_algorithm("dsac_rnd", "dsac", "rnd", description="DSAC+RND (Appendix E.9)")
