"""The paper's tables from run files: final return with its spread across seeds, FRG, and
rliable's IQM and probability of improvement (docs/experiments.md).

Pure functions of a ``Study`` (``ovde.analysis.collect``); the formatters return text.

- Final return of one run (Tables 3, 5, 6): the mean of ``eval_return_mean`` over its last
  epochs. ``last100``: the last ``min(last, epochs)`` epochs (Tables 5 and 6, "average
  return over last 100 epoch"). ``last8pct``: the last ``ceil(8% of the training epochs)``
  (those after the warm-up, ``learning_starts // steps_per_epoch`` epochs: the paper's
  epochs), at most ``last`` (Table 3, "last 8% epoch (or at most the last 100 epoch)"; the
  same window as summary.json's ``last_8pct_eval_return``). Default: ``last100`` on
  GridChaos, ``last8pct`` on every other env. nan evaluations (``eval_episodes=0``) are skipped.
- Spread across seeds of those per-seed values: ``std``, the sample standard deviation
  (ddof=1; one seed has none, shown blank); ``half-std``, half of it (what the paper's
  captions say); ``pop-std``, the population standard deviation (ddof=0), what Table 5's
  numbers are, its caption notwithstanding (docs/experiments.md); ``sem``, std / sqrt(seeds).
- FRG (Table 5): the first epoch at which any seed's evaluation reached the goal
  (``reached_goal > 0``); ``"N+"`` when none did in N epochs (N: the longest seed); blank for
  envs that do not report the goal (``reached_goal`` all nan).
- IQM (Agarwal et al. 2021, "Deep RL at the Edge of the Statistical Precipice"): the 25%
  trimmed mean of the per-seed final returns of one algorithm in one setting
  (``rliable.metrics.aggregate_iqm``) with a 95% percentile stratified-bootstrap interval
  (``rliable.library.get_interval_estimates``), and the probability of improvement
  P(X > Y) + P(X = Y) / 2 between two algorithms' per-seed final returns
  (``rliable.metrics.probability_of_improvement``, the Mann-Whitney U statistic over
  n_X * n_Y), with its interval from the same bootstrap.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ovde.analysis.collect import Run, Study, setting_label
from ovde.analysis.report import markdown_table
from ovde.config import ConfigError
from ovde.scoring import METRICS, check_choice, warmup_epochs, window_size

SPREADS: tuple[str, ...] = ("std", "half-std", "pop-std", "sem")
DEFAULT_REPS = 2000
"""Bootstrap replications (rliable's own default for probability-of-improvement and
performance-profile intervals; its 50000 for IQM takes minutes for the pairs here)."""
CONFIDENCE = 0.95


def default_metric(env_id: str) -> str:
    """``last100`` for GridChaos (Tables 5, 6), ``last8pct`` for every other env (Table 3)."""
    return "last100" if "GridChaos" in env_id else "last8pct"


def run_warmup_epochs(run: Run) -> int:
    """A run's warm-up epochs, from its config."""
    return warmup_epochs(int(run.config.get("learning_starts", 0)),
                         int(run.config.get("steps_per_epoch", 1)))


def final_return(run: Run, metric: str, last: int = 100) -> tuple[float, int]:
    """(mean evaluation return over the window, the window's epochs) of one run."""
    k = window_size(run.epochs, metric, last, run_warmup_epochs(run))
    tail = run.metrics["eval_return_mean"][-k:]
    tail = tail[np.isfinite(tail)]
    return (float(tail.mean()) if tail.size else math.nan), k


def spread(values: Sequence[float], kind: str) -> float:
    """Spread across seeds: sample std (ddof=1), half of it, population std (ddof=0), or
    std / sqrt(n); nan for n < 2."""
    check_choice("--spread", kind, SPREADS)
    v = np.asarray([x for x in values if math.isfinite(x)], dtype=np.float64)
    if v.size < 2:
        return math.nan
    sd = float(v.std(ddof=1))
    return {"std": sd, "half-std": 0.5 * sd, "pop-std": float(v.std(ddof=0)),
            "sem": sd / math.sqrt(v.size)}[kind]


def first_goal_epoch(run: Run) -> int | None:
    """The first epoch whose evaluation reached the goal (``reached_goal > 0``), or None."""
    hit = np.flatnonzero(np.nan_to_num(run.metrics["reached_goal"], nan=0.0) > 0)
    return int(run.metrics["epoch"][hit[0]]) if hit.size else None


def frg(runs: Sequence[Run]) -> tuple[int | None, str]:
    """(epoch or None, text): Table 5's FRG over the seeds ``runs``; text ``"N+"`` when no
    seed reached the goal in its N epochs (N: the longest), ``""`` when the env reports no
    goal."""
    if all(np.all(np.isnan(r.metrics["reached_goal"])) for r in runs):
        return None, ""
    firsts = [e for e in (first_goal_epoch(r) for r in runs) if e is not None]
    if firsts:
        return min(firsts), str(min(firsts))
    return None, f"{max(r.epochs for r in runs)}+"


@dataclass(frozen=True)
class ResultRow:
    """One (setting, algorithm) of the results table."""

    setting: tuple[tuple[str, Any], ...]
    algorithm: str
    metric: str
    seeds: tuple[Any, ...]
    scores: tuple[float, ...]
    """Each seed's final return (its mean over the window), in seed order."""
    windows: tuple[int, ...]
    """Each seed's number of epochs averaged."""
    mean: float
    spread: float
    frg_epoch: int | None
    frg: str

    @property
    def setting_label(self) -> str:
        return setting_label(self.setting)

    @property
    def window_text(self) -> str:
        lo, hi = min(self.windows), max(self.windows)
        return str(lo) if lo == hi else f"{lo}-{hi}"


def results(study: Study, metric: str | None = None, last: int = 100,
            spread_kind: str = "std") -> list[ResultRow]:
    """The results table's rows, one per setting and algorithm. ``metric=None``: the default
    of each setting's env (``default_metric``)."""
    if metric is not None:
        check_choice("--metric", metric, METRICS)
    check_choice("--spread", spread_kind, SPREADS)
    if last < 1:
        raise ConfigError(f"--last {last}: must be >= 1")
    rows = []
    for setting, algos in study.groups().items():
        for algo, runs in algos.items():
            m = metric or default_metric(str(runs[0].config["env_id"]))
            finals = [final_return(r, m, last) for r in runs]
            scores = tuple(f for f, _ in finals)
            finite = [s for s in scores if math.isfinite(s)]
            epoch, text = frg(runs)
            rows.append(ResultRow(
                setting, algo, m, tuple(r.seed for r in runs), scores,
                tuple(k for _, k in finals),
                float(np.mean(finite)) if finite else math.nan,
                spread(scores, spread_kind), epoch, text))
    return rows


# -- rliable --------------------------------------------------------------------------
@dataclass(frozen=True)
class IQMRow:
    setting: tuple[tuple[str, Any], ...]
    algorithm: str
    seeds: int
    iqm: float
    low: float
    high: float


@dataclass(frozen=True)
class PIRow:
    setting: tuple[tuple[str, Any], ...]
    x: str
    y: str
    seeds_x: int
    seeds_y: int
    p: float
    """P(X > Y) + P(X = Y) / 2 over one seed of X and one of Y."""
    low: float
    high: float


def _scores(row: ResultRow) -> np.ndarray:
    """Finite per-seed final returns as rliable's [num_runs, num_tasks=1] matrix."""
    s = np.asarray([x for x in row.scores if math.isfinite(x)], dtype=np.float64)
    return s.reshape(-1, 1)


def _interval(data: np.ndarray | tuple[np.ndarray, np.ndarray], func: Any, reps: int,
              seed: int) -> tuple[float, float, float]:
    """rliable's point estimate and percentile stratified-bootstrap interval, as
    ``rliable.library.get_interval_estimates`` computes them (``func`` on the data; the
    bootstrap's ``conf_int``), with a fresh ``RandomState(seed)`` per call, so each number
    depends only on its own inputs and the seed. With numpy's global state seeded by
    ``np.random.seed(seed)``, rliable's own function gives the same numbers
    (tests/test_analysis.py checks this).

    Departure from calling ``get_interval_estimates`` itself: rliable 1.2 draws the resampled
    indices from numpy's global random state and ignores its ``random_state`` argument
    (``StratifiedBootstrap.update_indices`` calls ``np.random.choice``), so its intervals are
    not reproducible without seeding global state; the subclasses below draw them from the
    bootstrap's own generator instead, the same stratified resampling otherwise.
    """
    bootstrap_cls = _seeded_bootstraps()
    rng = np.random.RandomState(seed)
    if isinstance(data, tuple):
        bs = bootstrap_cls[1](*data, seed=rng)
        point = func(*data)
    else:
        bs = bootstrap_cls[0](data, seed=rng)
        point = func(data)
    ci = bs.conf_int(func, reps=reps, size=CONFIDENCE, method="percentile")
    lo, hi = np.asarray(ci, dtype=np.float64).reshape(2, -1)[:, 0]
    return float(np.asarray(point).reshape(-1)[0]), float(lo), float(hi)


_BOOTSTRAPS: list[type] = []


def _seeded_bootstraps() -> list[type]:
    """rliable's StratifiedBootstrap (one sample, runs resampled within each task) and
    StratifiedIndependentBootstrap (two samples resampled independently), drawing their
    indices from the bootstrap's seeded generator (see ``_interval``)."""
    if _BOOTSTRAPS:
        return _BOOTSTRAPS
    from rliable import library as rly

    class SeededStratifiedBootstrap(rly.StratifiedBootstrap):
        def update_indices(self) -> tuple[np.ndarray, ...]:
            indices = self.generator.choice(self._num_items, self._args_shape, replace=True)
            return (indices, *self._strata_indices)

    class SeededStratifiedIndependentBootstrap(rly.StratifiedIndependentBootstrap):
        def _get_indices(self, num_runs: int, array_shape: tuple[int, ...],
                         strata_indices: list[np.ndarray]) -> tuple[np.ndarray, ...]:
            indices = self.generator.choice(num_runs, array_shape, replace=True)
            return (indices, *strata_indices)

    _BOOTSTRAPS.extend([SeededStratifiedBootstrap, SeededStratifiedIndependentBootstrap])
    return _BOOTSTRAPS


def iqm(rows: Sequence[ResultRow], reps: int = DEFAULT_REPS, seed: int = 0) -> list[IQMRow]:
    """IQM of each row's per-seed final returns with its 95% stratified-bootstrap interval."""
    from rliable import metrics

    _check_reps(reps)
    out = []
    for r in rows:
        s = _scores(r)
        if s.size == 0:
            continue
        p, lo, hi = _interval(s, lambda x: np.array([metrics.aggregate_iqm(x)]), reps, seed)
        out.append(IQMRow(r.setting, r.algorithm, int(s.shape[0]), p, lo, hi))
    return out


def probability_of_improvement(rows: Sequence[ResultRow], reps: int = DEFAULT_REPS,
                               seed: int = 0) -> list[PIRow]:
    """P(X > Y) for every pair of algorithms of a setting (X before Y in the table's order;
    P(Y > X) = 1 - P(X > Y)), with its 95% interval from rliable's stratified bootstrap of
    both samples."""
    from rliable import metrics

    _check_reps(reps)
    by_setting: dict[tuple[tuple[str, Any], ...], list[ResultRow]] = {}
    for r in rows:
        if _scores(r).size:
            by_setting.setdefault(r.setting, []).append(r)
    out = []
    for setting, group in by_setting.items():
        for i, x in enumerate(group):
            for y in group[i + 1:]:
                sx, sy = _scores(x), _scores(y)
                p, lo, hi = _interval((sx, sy), metrics.probability_of_improvement, reps, seed)
                out.append(PIRow(setting, x.algorithm, y.algorithm, int(sx.shape[0]),
                                 int(sy.shape[0]), p, lo, hi))
    return out


def _check_reps(reps: int) -> None:
    if reps < 1:
        raise ConfigError(f"--reps {reps}: must be >= 1")


# -- text -----------------------------------------------------------------------------
SPREAD_TEXT = {
    "std": "the sample standard deviation across seeds (ddof=1)",
    "half-std": "half the sample standard deviation across seeds (ddof=1; the paper's "
                "captions' \"half a standard deviation\")",
    "pop-std": "the population standard deviation across seeds (ddof=0; what Table 5's "
               "numbers are)",
    "sem": "the standard error across seeds (sample std, ddof=1, / sqrt(seeds))",
}
SPREAD_HEADER = {"std": "± std", "half-std": "± std/2", "pop-std": "± pop. std",
                 "sem": "± sem"}


def metric_text(metric: str, last: int = 100) -> str:
    return f"last {last}" if metric == "last100" else f"last 8% (<= {last})"


def caption(spread_kind: str, last: int = 100) -> str:
    return (f"Average evaluation return of each seed over its last epochs (metric last "
            f"{last}: the last {last} epochs, or all if fewer; last 8%: the last "
            f"ceil(8% of the epochs after the warm-up), at most {last}; column epochs: how many "
            "were averaged), "
            f"mean over seeds ± {SPREAD_TEXT[spread_kind]}. FRG: the first epoch at which "
            "any seed's evaluation reached the goal; N+: none did in N epochs; blank: the env "
            "has no goal.")


def _num(x: float, digits: int = 2) -> str:
    return "" if not math.isfinite(x) else f"{x:.{digits}f}"


def _result_cells(r: ResultRow, last: int) -> list[str]:
    return [r.setting_label, r.algorithm, metric_text(r.metric, last), r.window_text,
            _num(r.mean), _num(r.spread), str(len(r.seeds)), r.frg]


def results_markdown(rows: Sequence[ResultRow], spread_kind: str = "std",
                     last: int = 100) -> str:
    header = ["setting", "algorithm", "metric", "epochs", "return", SPREAD_HEADER[spread_kind],
              "seeds", "FRG"]
    return (caption(spread_kind, last) + "\n\n"
            + "\n".join(markdown_table(header, [_result_cells(r, last) for r in rows],
                                        right_from=3)) + "\n")


def _csv(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    w.writerows(rows)
    return buf.getvalue()


def _csv_num(x: float) -> str:
    return repr(float(x)) if math.isfinite(x) else ""


def results_csv(rows: Sequence[ResultRow], study: Study, spread_kind: str = "std") -> str:
    """One line per setting and algorithm; each setting key its own column; full precision;
    ``seed_scores`` lists the per-seed final returns in seed order, ``;``-separated."""
    keys = list(study.setting_keys)
    header = ["setting", *keys, "algorithm", "metric", "epochs_min", "epochs_max",
              "return_mean", "return_spread", "spread", "seeds", "seed_list", "seed_scores",
              "frg_epoch", "frg"]
    lines = []
    for r in rows:
        d = dict(r.setting)
        lines.append([r.setting_label, *[d.get(k, "") for k in keys], r.algorithm, r.metric,
                      min(r.windows), max(r.windows), _csv_num(r.mean), _csv_num(r.spread),
                      spread_kind, len(r.seeds), ";".join(str(s) for s in r.seeds),
                      ";".join(_csv_num(s) for s in r.scores),
                      "" if r.frg_epoch is None else r.frg_epoch, r.frg])
    return _csv(header, lines)


_TEX = {"\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "$": r"\$", "#": r"\#",
        "_": r"\_", "{": r"\{", "}": r"\}", "~": r"\textasciitilde{}",
        "^": r"\textasciicircum{}", "<=": r"$\leq$", "±": r"$\pm$"}


def tex_escape(text: str) -> str:
    out, i = [], 0
    while i < len(text):
        two = text[i:i + 2]
        if two in _TEX:
            out.append(_TEX[two])
            i += 2
            continue
        out.append(_TEX.get(text[i], text[i]))
        i += 1
    return "".join(out)


def results_latex(rows: Sequence[ResultRow], spread_kind: str = "std", last: int = 100) -> str:
    """A ``table`` with a booktabs ``tabular`` (``\\usepackage{booktabs}``) and the caption."""
    header = ["setting", "algorithm", "metric", "epochs", "return",
              SPREAD_HEADER[spread_kind], "seeds", "FRG"]
    body = [" & ".join(tex_escape(c) for c in _result_cells(r, last)) + r" \\" for r in rows]
    return "\n".join([
        "% needs \\usepackage{booktabs}",
        r"\begin{table}[t]", r"\centering",
        r"\caption{" + tex_escape(caption(spread_kind, last)) + "}",
        r"\label{tab:ovde-results}",
        r"\begin{tabular}{lllrrrrr}", r"\toprule",
        " & ".join(tex_escape(h) for h in header) + r" \\", r"\midrule",
        *body, r"\bottomrule", r"\end{tabular}", r"\end{table}", ""])


def iqm_caption(reps: int, seed: int) -> str:
    return (f"IQM (interquartile mean, the mean of the middle 50%) of the per-seed final "
            f"returns of each algorithm in each setting, with its {CONFIDENCE:.0%} "
            f"percentile stratified-bootstrap interval (rliable; {reps} replications, "
            f"seed {seed}).")


def iqm_markdown(rows: Sequence[IQMRow], reps: int, seed: int) -> str:
    cells = [[setting_label(r.setting), r.algorithm, str(r.seeds), _num(r.iqm), _num(r.low),
              _num(r.high)] for r in rows]
    return (iqm_caption(reps, seed) + "\n\n"
            + "\n".join(markdown_table(["setting", "algorithm", "seeds", "IQM", "95% CI low",
                                         "95% CI high"], cells, right_from=2)) + "\n")


def iqm_csv(rows: Sequence[IQMRow]) -> str:
    return _csv(["setting", "algorithm", "seeds", "iqm", "ci_low", "ci_high"],
                [[setting_label(r.setting), r.algorithm, r.seeds, _csv_num(r.iqm),
                  _csv_num(r.low), _csv_num(r.high)] for r in rows])


def pi_caption(reps: int, seed: int) -> str:
    return (f"Probability of improvement P(X > Y): the probability that a random seed of X "
            f"ends above a random seed of Y in the same setting, ties counting half "
            f"(Mann-Whitney U / (n_X n_Y); rliable), with its {CONFIDENCE:.0%} "
            f"stratified-bootstrap interval ({reps} replications, seed {seed}); "
            f"P(Y > X) = 1 - P(X > Y).")


def pi_markdown(rows: Sequence[PIRow], reps: int, seed: int) -> str:
    cells = [[setting_label(r.setting), r.x, r.y, f"{r.seeds_x} / {r.seeds_y}", _num(r.p, 3),
              _num(r.low, 3), _num(r.high, 3)] for r in rows]
    return (pi_caption(reps, seed) + "\n\n"
            + "\n".join(markdown_table(["setting", "X", "Y", "seeds", "P(X > Y)", "95% CI low",
                                         "95% CI high"], cells, right_from=3)) + "\n")


def pi_csv(rows: Sequence[PIRow]) -> str:
    return _csv(["setting", "x", "y", "seeds_x", "seeds_y", "p_x_gt_y", "ci_low", "ci_high"],
                [[setting_label(r.setting), r.x, r.y, r.seeds_x, r.seeds_y, _csv_num(r.p),
                  _csv_num(r.low), _csv_num(r.high)] for r in rows])
