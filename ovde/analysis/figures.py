"""The paper's figures from run files: learning curves (Figs. 4a-b, 8, 9, 11), final return
against a grid parameter (Figs. 4c, 10), wall time relative to SAC (Fig. 6), state-visit
heatmaps of several runs over one window of env steps (Fig. 7a-c), and the Kaplan-Meier
curves of the first success (``frg``; ``ovde.analysis.survival``).

Pure functions of a ``Study`` (``ovde.analysis.collect``) that write a PNG and a PDF each.
Matplotlib is used through ``Figure`` and the Agg canvas directly (as ``ovde.plots``), never
pyplot's global state.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ovde.analysis.collect import Study, format_value, setting_label, short_key
from ovde.analysis.tables import SPREADS, check_choice, default_metric, final_return, spread
from ovde.config import ConfigError
from ovde.drawing import panel_figure, save_figure, wrap_text

KINDS: tuple[str, ...] = ("curves", "sensitivity", "runtime", "visits", "frg")


def moving_average(values: np.ndarray, k: int) -> np.ndarray:
    """Uniform trailing moving average over ``k`` epochs: point t is the mean of epochs
    t-k+1 .. t (of the first t at the start, so nothing is dropped and nothing is taken from
    the future); k = 1 returns the values."""
    if k < 1:
        raise ConfigError(f"--smooth {k}: must be >= 1 (1: no smoothing)")
    v = np.asarray(values, dtype=np.float64)
    c = np.concatenate([[0.0], np.cumsum(v)])
    t = np.arange(1, v.size + 1)
    lo = np.maximum(t - k, 0)
    return (c[t] - c[lo]) / (t - lo)


def _spread_rows(stack: np.ndarray, kind: str) -> np.ndarray:
    """Column-wise spread across seeds (rows): the tables' std (ddof=1), half-std, pop-std
    (ddof=0) or sem."""
    n = stack.shape[0]
    if n < 2:
        return np.full(stack.shape[1], np.nan)
    sd = stack.std(axis=0, ddof=1)
    return {"std": sd, "half-std": 0.5 * sd, "pop-std": stack.std(axis=0, ddof=0),
            "sem": sd / math.sqrt(n)}[kind]


def _title(ax: Any, text: str, width: int = 48) -> None:
    """A panel's title, each line wrapped at spaces to ``width`` characters so that the
    titles of side-by-side panels (long env ids and grid values) do not run into each other."""
    ax.set_title(wrap_text(text, width), fontsize=10)


def _legend_label(text: str, width: int = 44) -> str:
    """A legend entry wrapped at spaces to ``width`` characters (later lines indented), so
    that long labels (an algorithm with its setting, the survival counts) keep the legend
    inside its panel instead of running into the next."""
    return wrap_text(text, width, indent="  ")


@dataclass(frozen=True)
class Curve:
    """One algorithm's learning curve in one setting: mean and spread across seeds of the
    smoothed per-seed evaluation returns, on the epochs all seeds have finished."""

    algorithm: str
    epochs: np.ndarray
    """1, 2, ...: the x axis, as in the paper's figures."""
    mean: np.ndarray
    spread: np.ndarray
    seeds: int
    steps_per_epoch: Any = None
    """The runs' common ``steps_per_epoch`` (None if they differ)."""


def curves(study: Study, smooth: int = 10, spread_kind: str = "std", key: str | None = None
           ) -> dict[tuple[tuple[str, Any], ...], list[Curve]]:
    """``{setting: [Curve per algorithm]}``. Each seed's ``eval_return_mean`` is smoothed
    (``moving_average``), then cut to the shortest seed's epochs (so every point averages the
    same seeds), and averaged across seeds; the x axis is the epoch, as in the paper's
    figures.

    ``key`` (e.g. ``ovd.explore_step``): its values become lines within one panel
    (``ovde_g explore_step=0.1``) instead of separate settings (Fig. 4a-b style)."""
    from ovde.analysis.collect import _sort_key

    check_choice("--spread", spread_kind, SPREADS)
    if key is not None:
        sensitivity_key(study, key)
    out = {}
    for setting, algos in study.groups(exclude=[] if key is None else [key]).items():
        lines: dict[str, list[Any]] = {}
        for algo, runs in algos.items():
            if key is None:
                lines[algo] = runs
                continue
            for v in sorted({r.config.get(key) for r in runs}, key=_sort_key):
                lines[f"{algo} {short_key(key)}={format_value(v)}"] = [
                    r for r in runs if r.config.get(key) == v]
        panel = []
        for algo, runs in lines.items():
            n = min(r.epochs for r in runs)
            stack = np.stack([moving_average(r.metrics["eval_return_mean"], smooth)[:n]
                              for r in runs])
            panel.append(Curve(algo, runs[0].metrics["epoch"][:n], stack.mean(axis=0),
                               _spread_rows(stack, spread_kind), len(runs),
                               _common(r.config.get("steps_per_epoch") for r in runs)))
        out[setting] = panel
    return out


def _common(values: Any) -> Any:
    distinct = set(values)
    return distinct.pop() if len(distinct) == 1 else None


def plot_curves(study: Study, out_base: Path, smooth: int = 10,
                spread_kind: str = "half-std", key: str | None = None) -> list[Path]:
    """One panel per setting, one line per algorithm (and value of ``key``) with a shaded
    spread; PNG and PDF."""
    data = curves(study, smooth, spread_kind, key)
    fig, axes = panel_figure(len(data))
    for ax, (setting, panel) in zip(axes, data.items(), strict=True):
        for i, c in enumerate(panel):
            colour = f"C{i % 10}"
            ax.plot(c.epochs, c.mean, color=colour, lw=1.5,
                    label=_legend_label(
                        f"{c.algorithm} ({c.seeds} seed{'s' if c.seeds != 1 else ''})"))
            if np.any(np.isfinite(c.spread)):
                ax.fill_between(c.epochs, c.mean - c.spread, c.mean + c.spread,
                                color=colour, alpha=0.2, lw=0)
        _title(ax, setting_label(setting))
        spe = _common(c.steps_per_epoch for c in panel)
        ax.set_xlabel("epoch" + (f" ({spe} env steps each)" if spe is not None else ""))
        ax.set_ylabel("evaluation return")
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    smoothing = "no smoothing" if smooth == 1 else f"moving average over {smooth} epochs"
    fig.suptitle(f"Evaluation return\nmean over seeds ± {spread_kind}; {smoothing}",
                 fontsize=10)
    return save_figure(fig, out_base, tight_layout=True)


def sensitivity_key(study: Study, key: str | None) -> str:
    """The grid parameter: ``key`` if the runs' configs have it, else the one key other
    than env_id that defines the settings; ConfigError if there is none or several."""
    from ovde.analysis.collect import config_keys

    if key is not None:
        known = config_keys(study)
        if key not in known:
            varying = [k for k in (*study.setting_keys, *study.variant_keys) if k != "env_id"]
            raise ConfigError(f"--key {key!r}: not a config key of the runs (keys that differ "
                              f"across them: {', '.join(varying) or 'none'})")
        return key
    candidates = [k for k in study.setting_keys
                  if k != "env_id" and len({str(r.config.get(k)) for r in study.runs}) > 1]
    if len(candidates) == 1:
        return candidates[0]
    if not candidates:
        raise ConfigError("--kind sensitivity: no config key other than the algorithm and "
                          "seed differs across the runs; name one with --key")
    raise ConfigError(f"--kind sensitivity: several keys differ across the runs "
                      f"({', '.join(candidates)}); choose one with --key")


@dataclass(frozen=True)
class SensitivityLine:
    algorithm: str
    x: tuple[Any, ...]
    mean: np.ndarray
    spread: np.ndarray
    seeds: tuple[int, ...]


def sensitivity(study: Study, key: str, metric: str | None = None, last: int = 100,
                spread_kind: str = "std"
                ) -> dict[tuple[tuple[str, Any], ...], list[SensitivityLine]]:
    """``{other setting: [line per algorithm]}``: the tables' final return (mean ± spread
    across seeds) at each value of ``key``, the values in sorted order."""
    from ovde.analysis.collect import _sort_key

    check_choice("--spread", spread_kind, SPREADS)
    panels: dict[tuple[tuple[str, Any], ...], dict[str, dict[Any, list[float]]]] = {}
    for setting, algos in study.groups(exclude=[key]).items():
        for algo, runs in algos.items():
            for r in runs:
                m = metric or default_metric(str(r.config["env_id"]))
                score, _ = final_return(r, m, last)
                panels.setdefault(setting, {}).setdefault(algo, {}).setdefault(
                    r.config.get(key), []).append(score)
    out = {}
    for setting, by_algo in panels.items():
        lines = []
        for algo, by_x in by_algo.items():
            xs = tuple(sorted(by_x, key=_sort_key))
            lines.append(SensitivityLine(
                algo, xs,
                np.array([np.nanmean(by_x[x]) if np.any(np.isfinite(by_x[x])) else np.nan
                          for x in xs]),
                np.array([spread(by_x[x], spread_kind) for x in xs]),
                tuple(len(by_x[x]) for x in xs)))
        out[setting] = lines
    return out


def _log_axis(xs: Sequence[float]) -> bool:
    """A log x axis for positive values that span two decades or more (Fig. 4c's explore
    steps 0.0005-0.8 would crowd at the left of a linear axis)."""
    return bool(xs) and min(xs) > 0 and math.log10(max(xs) / min(xs)) >= 2 - 1e-9


def plot_sensitivity(study: Study, out_base: Path, key: str | None = None,
                     metric: str | None = None, last: int = 100,
                     spread_kind: str = "half-std") -> list[Path]:
    """Final return against the grid parameter, error bars = the spread; PNG and PDF."""
    key = sensitivity_key(study, key)
    data = sensitivity(study, key, metric, last, spread_kind)
    fig, axes = panel_figure(len(data))
    for ax, (setting, lines) in zip(axes, data.items(), strict=True):
        all_x = [x for ln in lines for x in ln.x]
        numeric = all(isinstance(x, int | float) and not isinstance(x, bool) for x in all_x)
        categories = sorted({format_value(x) for x in all_x}) if not numeric else []
        for i, ln in enumerate(lines):
            xs = (np.asarray(ln.x, dtype=np.float64) if numeric
                  else np.array([categories.index(format_value(x)) for x in ln.x]))
            ax.errorbar(xs, ln.mean, yerr=np.nan_to_num(ln.spread, nan=0.0), marker="o",
                        ms=4, capsize=3, lw=1.2, color=f"C{i % 10}",
                        label=_legend_label(ln.algorithm))
        if not numeric:
            ax.set_xticks(range(len(categories)), categories)
        elif _log_axis(all_x):
            ax.set_xscale("log")
        _title(ax, setting_label(setting) if setting else "all runs")
        ax.set_xlabel(short_key(key) if key.count(".") <= 1 else key)
        ax.set_ylabel("final evaluation return")
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    what = metric or "last100 on GridChaos, last8pct otherwise"
    fig.suptitle(f"Final return against {key}\nmean over seeds ± {spread_kind}; {what}",
                 fontsize=10)
    return save_figure(fig, out_base, tight_layout=True)


@dataclass(frozen=True)
class Runtime:
    algorithm: str
    ratio: float
    """Mean over seeds of wall seconds per env step, over the reference's mean."""
    spread: float
    seeds: int


def runtimes(study: Study, spread_kind: str = "std"
             ) -> dict[tuple[tuple[str, Any], ...], tuple[str, bool, list[Runtime]]]:
    """``{setting: (reference algorithm, is it SAC, [Runtime per algorithm])}``.

    Each run's cost is wall seconds per env step (summary.json's ``wall_s`` and
    ``env_steps``, else the last metrics row's), so a run stopped early compares fairly; for
    runs of equal length the ratio is the ratio of wall times (Fig. 6). The reference is SAC
    (plain ``sac``, else the first ``sac`` variant); with no SAC run in a setting, the first
    algorithm in the table's order. The spread is across the algorithm's seeds, of each
    seed's cost over the reference's mean.
    """
    check_choice("--spread", spread_kind, SPREADS)
    out = {}
    for setting, algos in study.groups().items():
        cost = {a: [w / s for w, s in (r.wall_and_steps() for r in runs)]
                for a, runs in algos.items()}
        sac = [a for a in algos if a.split(" ")[0] == "sac"]
        ref = "sac" if "sac" in algos else (sac[0] if sac else next(iter(algos)))
        base = float(np.mean(cost[ref]))
        if not base > 0:
            raise ConfigError(f"setting {setting_label(setting)}: the reference {ref} has "
                              f"wall time {base:g} s per step; cannot take ratios")
        out[setting] = (ref, bool(sac), [
            Runtime(a, float(np.mean(c)) / base, spread([x / base for x in c], spread_kind),
                    len(c)) for a, c in cost.items()])
    return out


def plot_runtime(study: Study, out_base: Path, spread_kind: str = "half-std") -> list[Path]:
    """Bars of wall time per env step relative to SAC, one panel per setting; PNG and PDF."""
    data = runtimes(study, spread_kind)
    fig, axes = panel_figure(len(data))
    for ax, (setting, (ref, is_sac, rows)) in zip(axes, data.items(), strict=True):
        xs = np.arange(len(rows))
        ratios = np.array([r.ratio for r in rows])
        bars = ax.bar(xs, ratios, yerr=np.nan_to_num([r.spread for r in rows], nan=0.0),
                      capsize=3, color=[f"C{i % 10}" for i in range(len(rows))])
        for b, r in zip(bars, rows, strict=True):
            top = r.ratio + (r.spread if math.isfinite(r.spread) else 0.0)
            ax.annotate(f"{r.ratio:.2f}x", (b.get_x() + b.get_width() / 2, top),
                        ha="center", va="bottom", fontsize=8, xytext=(0, 2),
                        textcoords="offset points")
        tops = ratios + np.nan_to_num([r.spread for r in rows], nan=0.0)
        ax.set_ylim(0.0, 1.18 * max(1.0, float(np.max(tops))))
        ax.axhline(1.0, color="black", lw=0.8, ls="--")
        ax.set_xticks(xs, [r.algorithm for r in rows], rotation=20, ha="right")
        ax.set_ylabel(f"wall time per step / {ref}'s")
        title = setting_label(setting)
        if not is_sac:
            title += f"\nrelative to {ref} (no SAC run)"
        _title(ax, title)
        ax.grid(alpha=0.3, axis="y")
    if all(is_sac for _, is_sac, _ in data.values()):
        against = "SAC"
    elif not any(is_sac for _, is_sac, _ in data.values()):
        against = f"{next(iter(data.values()))[0]} (no SAC run)"
    else:
        against = "SAC (where a setting has no SAC run: its first algorithm)"
    fig.suptitle(f"Wall time per env step relative to {against}\nmean over seeds "
                 f"± {spread_kind}", fontsize=10)
    return save_figure(fig, out_base, tight_layout=True)


def visit_panels(study: Study, start: int | None = None, stop: int | None = None
                 ) -> tuple[list[tuple[str, np.ndarray]], tuple[float, ...], int, int, Any]:
    """Each run's state visits of env steps start + 1 .. stop (``VisitWindows.between``), in
    the tables' order (setting, algorithm, seed): (panels [(label, counts)], extent, start,
    stop, the first run's env or None). ``stop`` defaults to the fewest steps any run
    recorded, so every panel covers the same window."""
    from ovde.analysis.inspect import run_visit_windows

    if not study.runs:
        raise ConfigError("--kind visits: no runs")
    records = []
    for setting, algos in study.groups().items():
        for algo, runs in algos.items():
            for r in runs:
                windows, _ = run_visit_windows(r.path)
                label = f"{algo}, seed {r.seed}"
                if len(study.groups()) > 1:
                    label = f"{setting_label(setting)}\n{label}"
                records.append((r, label, windows))
    a = 0 if start is None else int(start)
    b = min(w.env_steps for _, _, w in records) if stop is None else int(stop)
    panels = []
    for r, label, windows in records:
        try:
            panels.append((label, windows.between(a, b)))
        except ConfigError as exc:
            raise ConfigError(f"{r.path}: {exc}") from None
    extents = {w.extent for _, _, w in records}
    if len(extents) > 1:
        raise ConfigError(f"--kind visits: the runs' position bounds differ ({sorted(extents)})")
    env = None
    try:
        from ovde.config import Config
        from ovde.trainer import make_env

        cfg = Config.from_dict(_read_yaml(records[0][0].path))
        env = make_env(cfg).unwrapped
    except Exception:  # noqa: BLE001 - the map's walls are a decoration; draw without them
        env = None
    return panels, extents.pop(), a, b, env


def _read_yaml(run_dir: Path) -> dict[str, Any]:
    from ovde.config import read_yaml_file

    data = read_yaml_file(Path(run_dir) / "config.yaml", str(Path(run_dir) / "config.yaml"))
    return data if isinstance(data, dict) else {}


def plot_visit_heatmaps(study: Study, out_base: Path, start: int | None = None,
                        stop: int | None = None) -> list[Path]:
    """Fig. 7a-c: the runs' state-visit heatmaps side by side on one log colour scale over the
    same window of env steps; PNG, PDF and CSV (one row per cell, a column per run)."""
    from ovde.analysis.inspect_draw import plot_visits

    panels, extent, a, b, env = visit_panels(study, start, stop)
    return plot_visits(panels, extent, out_base,
                       f"State visits, env steps {a + 1}-{b} (Fig. 7a-c)", env)


def plot_frg(study: Study, out_base: Path) -> list[Path]:
    """Kaplan-Meier curves of the first success: one panel per setting whose env reports the
    goal and kind of success (evaluation, training), one step line per algorithm (the share
    of its runs not yet successful after each epoch; the first drawn thickest, so that
    overlapping curves stay visible), ``+`` where a run was censored, a dotted line at the end
    of the warm-up; PNG and PDF. ConfigError if no env reports the
    goal."""
    from ovde.analysis import survival

    rows = survival.survival(study)
    if not rows:
        raise ConfigError("--kind frg: no run's env reports reached_goal (GridChaos does); "
                          "nothing to draw")
    panels: dict[tuple[Any, str], list[survival.SurvivalRow]] = {}
    for r in rows:
        panels.setdefault((r.setting, r.kind), []).append(r)
    fig, axes = panel_figure(len(panels))
    for ax, ((setting, kind), group) in zip(axes, panels.items(), strict=True):
        end = max(r.km.followup for r in group)
        for i, r in enumerate(group):
            colour = f"C{i % 10}"
            km = r.km
            xs = np.concatenate([[0.0], km.times, [float(km.followup)]])  # to its own end
            ys = np.concatenate([[1.0], km.survival, [km.survival[-1]]])
            # earlier lines thicker, so that curves lying on each other (all at 1) all show
            ax.step(xs, ys, where="post", color=colour, lw=1.2 + 1.0 * (len(group) - 1 - i),
                    label=_legend_label(f"{r.algorithm} ({r.succeeded}/{r.times.size} "
                                        f"succeeded, median {survival.median_text(km)})"))
            if km.censored_times.size:
                ax.plot(km.censored_times, km.at(km.censored_times), "+", color=colour,
                        ms=10, mew=1.5)
        warm = {r.warmup for r in group}
        if len(warm) == 1 and (w := warm.pop()):
            ax.axvline(w, color="grey", ls=":", lw=1.0, label=f"end of warm-up ({w} epochs)")
        _title(ax, f"{setting_label(setting)}\nfirst {kind} success")
        ax.set_xlim(0, end * 1.02)
        ax.set_ylim(-0.03, 1.05)
        ax.set_xlabel("epoch (from the run's start, warm-up included)")
        ax.set_ylabel("share of seeds not yet successful")
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=7)
    fig.suptitle("First success: Kaplan-Meier estimate (scipy.stats.ecdf)\n+ : a run "
                 "censored there (never succeeded in its epochs)", fontsize=10)
    return save_figure(fig, out_base, tight_layout=True)


def plot(study: Study, kind: str, out_dir: Path, smooth: int = 10, key: str | None = None,
         metric: str | None = None, last: int = 100, spread_kind: str = "half-std",
         start: int | None = None, stop: int | None = None) -> list[Path]:
    """Draw one ``kind`` of figure into ``out_dir/<kind>.png`` and ``.pdf`` (visits: also
    ``.csv``). The spread defaults to half a standard deviation, as the paper's figure captions
    say (Figs. 4, 6, 8-11); the tables default to a full one. ``start``/``stop``: the window
    of env steps of ``visits``."""
    check_choice("--kind", kind, KINDS)
    base = Path(out_dir) / kind
    if kind == "visits":
        return plot_visit_heatmaps(study, base, start, stop)
    if kind == "curves":
        return plot_curves(study, base, smooth, spread_kind, key)
    if kind == "sensitivity":
        return plot_sensitivity(study, base, key, metric, last, spread_kind)
    if kind == "frg":
        return plot_frg(study, base)
    return plot_runtime(study, base, spread_kind)


__all__: Sequence[str] = [
    "KINDS", "Curve", "Runtime", "SensitivityLine", "curves", "moving_average", "plot",
    "plot_curves", "plot_frg", "plot_runtime", "plot_sensitivity", "plot_visit_heatmaps",
    "runtimes", "sensitivity", "sensitivity_key", "visit_panels",
]
