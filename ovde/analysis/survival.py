"""First success as a censored time-to-event: Kaplan-Meier curves, their median with a 95%
interval, the share of seeds that succeeded, and the log-rank test between algorithms
(docs/experiments.md, "First success as a time-to-event").

Table 5's FRG is the first epoch at which *any* seed reached the goal: the minimum over
seeds, set by one lucky seed, and blind to the seeds that never succeed. Here each run gives
one (time, event) pair instead:

- **time**: the first epoch at which the run succeeded, in the same epochs as ``ovde
  table``'s FRG column and metrics.csv's ``epoch``: counted from the run's first env step,
  the warm-up's ``learning_starts // steps_per_epoch`` epochs included (docs/decisions.md;
  the paper's training epoch is ours minus the warm-up, 100 epochs in ``paper-gridchaos``,
  so its 1250 training epochs are our 1350). A shift of every time by the same warm-up
  moves the curves and medians by it and leaves the log-rank test unchanged.
- **event**: True if the run succeeded; False if it never did, and the time is then the
  epochs it ran (its budget, or as far as an unfinished run got): right-censored, "not before
  this epoch".

Two kinds of success (``KINDS``): ``evaluation``, the first epoch whose evaluation episodes
reached the goal (``reached_goal > 0`` in metrics.csv, as FRG; every run, finished or not);
``training``, the first epoch in which a training episode reached it (summary.json's
``frg_train_epoch``, censored at its ``epochs``; runs without a summary.json are left out,
their training episodes are not recorded elsewhere). Only settings whose env reports
``reached_goal`` (GridChaos; ``tables.frg`` not blank) are analysed.

The estimator and the test are scipy's (>= 1.11): ``scipy.stats.ecdf`` of a
``scipy.stats.CensoredData`` sample gives the Kaplan-Meier survival function S(t), the share
of runs not yet successful after epoch t, with Greenwood's variance and a pointwise 95%
``log-log`` confidence band (``sf.confidence_interval(method="log-log")``, which stays within
[0, 1]); ``scipy.stats.logrank`` compares two samples (two-sided). Conventions:

- **median**: the smallest observed epoch t with S(t) <= 0.5 (lifelines' convention; R's
  survfit would average with the next event time where S is exactly 0.5); ``inf`` when S
  never falls to 0.5 ("not reached": fewer than half the runs succeeded within the follow-up,
  the text ``N+`` with N the longest run).
- **its 95% interval**: where the band's bounds cross 0.5 (lifelines' ``median_survival_times``
  of the band; Brookmeyer-Crowley's interval would invert the test instead): the low end is
  the first epoch at which the lower bound is <= 0.5, the high end the first at which the
  upper bound is, ``inf`` if it never is. The log-log band is undefined where S is 1 or 0;
  where S = 1 (no success yet) it is [1, 1] (Greenwood's variance is 0 there); where S = 0
  (every run still at risk succeeded) its low end is 0 and its high end keeps its last defined
  value, so the median's interval is not narrower than the data allow (a single successful
  run: [t, N+]).
- **log-rank**: ``nan`` statistic and p-value, with a reason, when it is undefined: no run of
  either algorithm succeeded (the two curves are both flat at 1, nothing to compare; p = 1
  would read as a finding), or the variance of the statistic is 0 (e.g. one run each, both
  succeeding at the same epoch).
- Epochs are whole numbers and ties are kept: a success and a censoring at the same epoch
  count the censored run as at risk there (the usual convention, scipy's).
"""

from __future__ import annotations

import csv
import io
import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ovde.analysis.collect import Run, Study, setting_label
from ovde.analysis.report import markdown_table
from ovde.analysis.tables import first_goal_epoch, frg, run_warmup_epochs

KINDS: tuple[str, ...] = ("evaluation", "training")
CONFIDENCE = 0.95
_TOL = 1e-12
"""S(t) <= 0.5 is tested as S(t) <= 0.5 + _TOL: a product such as 4/5 * 5/8 is 0.5 up to
rounding."""


# -- one run -----------------------------------------------------------------------------
def eval_first_success(run: Run) -> tuple[int, bool] | None:
    """(time, event) of the run's first evaluation that reached the goal: (its epoch, True),
    or (the run's epochs, False) if none did; None if the run reports no goal
    (``reached_goal`` all nan)."""
    if np.all(np.isnan(run.metrics["reached_goal"])):
        return None
    first = first_goal_epoch(run)
    return (first, True) if first is not None else (run.epochs, False)


def train_first_success(run: Run) -> tuple[int, bool] | None:
    """(time, event) of the first training episode that reached the goal: summary.json's
    (``frg_train_epoch``, True), or (its ``epochs``, False) when that is null; None without a
    summary.json that has the key (an unfinished run) or when the run reports no goal."""
    s = run.summary
    if s is None or "frg_train_epoch" not in s or np.all(np.isnan(run.metrics["reached_goal"])):
        return None
    first = s["frg_train_epoch"]
    if isinstance(first, int | float) and not isinstance(first, bool):
        return int(first), True
    epochs = s.get("epochs")
    return (int(epochs) if isinstance(epochs, int | float) else run.epochs), False


def first_successes(runs: Sequence[Run], kind: str) -> tuple[np.ndarray, np.ndarray, int]:
    """(times [n] int, events [n] bool, runs left out) of ``runs`` for ``kind``
    (``evaluation`` or ``training``), in the runs' order."""
    if kind not in KINDS:
        raise ValueError(f"kind {kind!r}: expected one of {', '.join(KINDS)}")
    get = eval_first_success if kind == "evaluation" else train_first_success
    pairs = [p for p in (get(r) for r in runs) if p is not None]
    times = np.array([t for t, _ in pairs], dtype=np.int64)
    events = np.array([e for _, e in pairs], dtype=bool)
    return times, events, len(runs) - len(pairs)


# -- Kaplan-Meier ------------------------------------------------------------------------
@dataclass(frozen=True)
class KaplanMeier:
    """The Kaplan-Meier estimate of one sample of (time, event) pairs."""

    times: np.ndarray
    """The distinct observed times (events and censorings), ascending."""
    survival: np.ndarray
    """S(t) just after each of ``times``: the share of runs not yet successful."""
    low: np.ndarray
    high: np.ndarray
    """The pointwise 95% log-log band of S at ``times`` (undefined points filled as the
    module docstring says)."""
    n: int
    events: int
    median: float
    """The smallest time with S <= 0.5; inf if S never falls to 0.5."""
    median_low: float
    median_high: float
    """The 95% interval of the median: where ``low`` and ``high`` first fall to 0.5 (inf:
    never)."""
    censored_times: np.ndarray
    """The censoring times, one per censored run (with repeats), ascending."""

    @property
    def followup(self) -> int:
        """The longest observed time (N of the ``N+`` texts)."""
        return int(self.times[-1])

    def at(self, t: float | np.ndarray) -> np.ndarray:
        """S at ``t`` (right-continuous step function; 1 before the first time)."""
        idx = np.searchsorted(self.times, np.asarray(t, dtype=np.float64), side="right") - 1
        return np.where(idx >= 0, self.survival[np.maximum(idx, 0)], 1.0)


def first_crossing(times: np.ndarray, probabilities: np.ndarray, level: float = 0.5) -> float:
    """The first of ``times`` at which ``probabilities`` is <= ``level``; inf if none is."""
    hit = np.flatnonzero(np.asarray(probabilities) <= level + _TOL)
    return float(times[hit[0]]) if hit.size else math.inf


def _fill_band(survival: np.ndarray, low: np.ndarray, high: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
    """The log-log band where scipy leaves it undefined (nan): [1, 1] where S = 1; where
    S = 0, the low end 0 and the high end its last defined value (1 if none)."""
    low, high = low.copy(), high.copy()
    one = survival >= 1.0 - _TOL
    low[one & np.isnan(low)] = 1.0
    high[one & np.isnan(high)] = 1.0
    low[np.isnan(low)] = 0.0
    last = 1.0
    for i in range(high.size):
        if np.isnan(high[i]):
            high[i] = last
        last = high[i]
    return low, high


def kaplan_meier(times: Sequence[float] | np.ndarray, events: Sequence[bool] | np.ndarray,
                 confidence: float = CONFIDENCE) -> KaplanMeier:
    """The Kaplan-Meier estimate (``scipy.stats.ecdf`` of ``CensoredData``: ``uncensored``
    the event times, ``right`` the censoring times) with its log-log band, the median and
    the median's interval. ValueError for an empty sample."""
    from scipy.stats import CensoredData, ecdf

    t = np.asarray(times, dtype=np.float64)
    e = np.asarray(events, dtype=bool)
    if t.size == 0 or t.shape != e.shape:
        raise ValueError(f"kaplan_meier: need one event flag per time, at least one "
                         f"(got {t.size} times, {e.size} flags)")
    data = CensoredData(uncensored=t[e], right=t[~e])
    sf = ecdf(data).sf
    with warnings.catch_warnings():  # "undefined at some observations": S is 0 or 1 there
        warnings.simplefilter("ignore", RuntimeWarning)
        band = sf.confidence_interval(confidence, method="log-log")
    surv = np.asarray(sf.probabilities, dtype=np.float64)
    low, high = _fill_band(surv, np.asarray(band.low.probabilities, dtype=np.float64),
                           np.asarray(band.high.probabilities, dtype=np.float64))
    at = np.asarray(sf.quantiles, dtype=np.float64)
    return KaplanMeier(at, surv, low, high, int(t.size), int(e.sum()),
                       first_crossing(at, surv), first_crossing(at, low),
                       first_crossing(at, high), np.sort(t[~e]))


# -- log-rank ----------------------------------------------------------------------------
@dataclass(frozen=True)
class LogRank:
    statistic: float
    """scipy's: (observed - expected successes of the first sample) / sqrt(variance), a
    standard normal under the null (its square is the usual chi-square with 1 df)."""
    pvalue: float
    """Two-sided."""
    reason: str = ""
    """Why both are nan (empty when they are defined)."""


def logrank(times_x: Sequence[float] | np.ndarray, events_x: Sequence[bool] | np.ndarray,
            times_y: Sequence[float] | np.ndarray, events_y: Sequence[bool] | np.ndarray
            ) -> LogRank:
    """The two-sided log-rank test of two censored samples (``scipy.stats.logrank``); nan
    with a reason where it is undefined (module docstring)."""
    from scipy.stats import CensoredData
    from scipy.stats import logrank as scipy_logrank

    tx, ex = np.asarray(times_x, dtype=np.float64), np.asarray(events_x, dtype=bool)
    ty, ey = np.asarray(times_y, dtype=np.float64), np.asarray(events_y, dtype=bool)
    if tx.size == 0 or ty.size == 0:
        return LogRank(math.nan, math.nan, "a sample is empty")
    if not ex.any() and not ey.any():
        return LogRank(math.nan, math.nan, "no run of either succeeded")
    with warnings.catch_warnings(), np.errstate(divide="ignore", invalid="ignore"):
        warnings.simplefilter("ignore", RuntimeWarning)
        res = scipy_logrank(CensoredData(uncensored=tx[ex], right=tx[~ex]),
                            CensoredData(uncensored=ty[ey], right=ty[~ey]))
    z, p = float(res.statistic), float(res.pvalue)
    if not (math.isfinite(z) and math.isfinite(p)):
        return LogRank(math.nan, math.nan, "the statistic's variance is 0 (too few runs at "
                                           "risk at the successes)")
    return LogRank(z, p)


# -- a study -----------------------------------------------------------------------------
@dataclass(frozen=True)
class SurvivalRow:
    """One (setting, algorithm, kind of success) of the survival table."""

    setting: tuple[tuple[str, Any], ...]
    algorithm: str
    kind: str
    times: np.ndarray
    events: np.ndarray
    left_out: int
    """Runs without this kind of record (training: no summary.json)."""
    km: KaplanMeier
    frg_epoch: int | None
    frg: str
    """Table 5's FRG for this kind: the minimum first-success epoch over the runs; ``N+``
    when none succeeded in N epochs."""
    warmup: int | None
    """The runs' common warm-up epochs (None if they differ)."""

    @property
    def setting_label(self) -> str:
        return setting_label(self.setting)

    @property
    def succeeded(self) -> int:
        return int(self.events.sum())

    @property
    def share(self) -> float:
        return self.succeeded / self.times.size


def _min_text(times: np.ndarray, events: np.ndarray) -> tuple[int | None, str]:
    if events.any():
        m = int(times[events].min())
        return m, str(m)
    return None, f"{int(times.max())}+"


def survival(study: Study) -> list[SurvivalRow]:
    """Rows per setting whose env reports the goal, algorithm, and kind (evaluation, then
    training), in the results table's order; a kind with no usable run is left out."""
    rows = []
    for setting, algos in study.groups().items():
        for algo, runs in algos.items():
            if not frg(runs)[1]:  # the env reports no goal
                continue
            distinct = {run_warmup_epochs(r) for r in runs}
            warm = distinct.pop() if len(distinct) == 1 else None
            for kind in KINDS:
                t, e, left = first_successes(runs, kind)
                if t.size == 0:
                    continue
                epoch, text = frg(runs) if kind == "evaluation" else _min_text(t, e)
                rows.append(SurvivalRow(setting, algo, kind, t, e, left, kaplan_meier(t, e),
                                        epoch, text, warm))
    return rows


@dataclass(frozen=True)
class PairRow:
    """The log-rank test between two algorithms of one setting, for one kind of success."""

    setting: tuple[tuple[str, Any], ...]
    kind: str
    x: SurvivalRow
    y: SurvivalRow
    test: LogRank


def logrank_pairs(rows: Sequence[SurvivalRow]) -> list[PairRow]:
    """The log-rank test between every pair of algorithms within a setting and kind (X
    before Y in the table's order)."""
    groups: dict[tuple[Any, str], list[SurvivalRow]] = {}
    for r in rows:
        groups.setdefault((r.setting, r.kind), []).append(r)
    out = []
    for (setting, kind), group in groups.items():
        for i, x in enumerate(group):
            for y in group[i + 1:]:
                out.append(PairRow(setting, kind, x, y,
                                   logrank(x.times, x.events, y.times, y.events)))
    return out


# -- text --------------------------------------------------------------------------------
def epoch_text(t: float, followup: int) -> str:
    """An epoch, or ``N+`` (not reached within the ``followup`` of N epochs) for inf."""
    return f"{followup}+" if math.isinf(t) else f"{t:.0f}"


def median_text(km: KaplanMeier) -> str:
    return epoch_text(km.median, km.followup)


def interval_text(km: KaplanMeier) -> str:
    return (f"[{epoch_text(km.median_low, km.followup)}, "
            f"{epoch_text(km.median_high, km.followup)}]")


def _warmup_note(rows: Sequence[SurvivalRow]) -> str:
    warm = {r.warmup for r in rows}
    if len(warm) == 1 and None not in warm:
        w = warm.pop()
        return (f" The runs' warm-up is {w} epochs: the paper's training epoch is ours "
                f"minus {w}.")
    return " The warm-up differs among the runs (survival.csv's warmup_epochs column)."


def survival_caption(rows: Sequence[SurvivalRow]) -> str:
    return ("First success as a time-to-event: per run, the first epoch at which an "
            "evaluation (kind evaluation: reached_goal > 0 in metrics.csv) or a training "
            "episode (kind training: summary.json's frg_train_epoch) reached the goal; a run "
            "that never did is right-censored at its epochs. Epochs count from the run's "
            "start, the warm-up included, as the FRG column of results.md."
            + _warmup_note(rows)
            + " FRG: Table 5's, the minimum over the seeds. KM median: the first epoch at "
            "which the Kaplan-Meier estimate of the share not yet successful is <= 0.5 "
            "(scipy.stats.ecdf); N+: not reached in the N epochs of the longest run. 95% CI: "
            "where the pointwise log-log 95% band of that estimate crosses 0.5; an upper end "
            "N+: the band's upper edge does not reach 0.5 by the last observed epoch N (also "
            "when every seed succeeded: the band is undefined where the estimate is 0). "
            "left out: "
            "runs without that record (training: no summary.json).")


def survival_markdown(rows: Sequence[SurvivalRow]) -> str:
    cells = [[r.setting_label, r.algorithm, r.kind, str(r.times.size),
              f"{r.succeeded}/{r.times.size} ({r.share:.0%})", r.frg, median_text(r.km),
              interval_text(r.km), str(r.left_out)] for r in rows]
    return (survival_caption(rows) + "\n\n"
            + "\n".join(markdown_table(["setting", "algorithm", "first success", "seeds",
                                        "succeeded", "FRG", "KM median", "95% CI",
                                        "left out"], cells, right_from=3)) + "\n")


def _csv(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    w.writerows(rows)
    return buf.getvalue()


def _num(x: float) -> str:
    """Full precision; ``inf`` stays ``inf`` (not reached), nan is blank."""
    return "" if math.isnan(x) else repr(float(x))


def survival_csv(rows: Sequence[SurvivalRow]) -> str:
    """One line per setting, algorithm and kind, full precision; ``times`` and ``events``
    list each run's (time, event) pair, ``;``-separated (1 = succeeded, 0 = censored);
    ``median``, ``median_low``, ``median_high`` are ``inf`` when not reached."""
    header = ["setting", "algorithm", "kind", "seeds", "succeeded", "share", "frg_epoch",
              "frg", "km_median", "km_median_low", "km_median_high", "followup",
              "warmup_epochs", "left_out", "times", "events"]
    return _csv(header, [
        [r.setting_label, r.algorithm, r.kind, r.times.size, r.succeeded, repr(r.share),
         "" if r.frg_epoch is None else r.frg_epoch, r.frg, _num(r.km.median),
         _num(r.km.median_low), _num(r.km.median_high), r.km.followup,
         "" if r.warmup is None else r.warmup, r.left_out,
         ";".join(str(int(t)) for t in r.times), ";".join(str(int(e)) for e in r.events)]
        for r in rows])


def logrank_caption() -> str:
    return ("Log-rank test (scipy.stats.logrank, two-sided) of the first-success times of "
            "two algorithms in the same setting, censored runs included: z = (observed - "
            "expected successes of X) / sqrt(variance), p its two-sided p-value; blank with "
            "the reason where the test is undefined (no run of either succeeded, or a "
            "variance of 0). Five seeds that all succeed against five that never do give "
            "p of about 0.002; a large p is no evidence of equality. The test takes the two "
            "samples as independent: on an env whose evaluation episodes follow the seed "
            "whatever the actions (GridChaos), two arms of one seed play the same episodes "
            "until one succeeds, a pairing it ignores; and each row is one of many pairs, "
            "not corrected for multiplicity.")


def logrank_markdown(pairs: Sequence[PairRow]) -> str:
    def z(p: PairRow) -> str:
        return "" if math.isnan(p.test.statistic) else f"{p.test.statistic:.3f}"

    def pv(p: PairRow) -> str:
        return p.test.reason if math.isnan(p.test.pvalue) else f"{p.test.pvalue:.4f}"

    cells = [[setting_label(p.setting), p.kind, p.x.algorithm, p.y.algorithm,
              f"{p.x.times.size} / {p.y.times.size}",
              f"{p.x.succeeded} / {p.y.succeeded}", z(p), pv(p)] for p in pairs]
    return (logrank_caption() + "\n\n"
            + "\n".join(markdown_table(["setting", "first success", "X", "Y", "seeds",
                                        "succeeded", "z", "p"], cells, right_from=4)) + "\n")


def logrank_csv(pairs: Sequence[PairRow]) -> str:
    return _csv(["setting", "kind", "x", "y", "seeds_x", "seeds_y", "succeeded_x",
                 "succeeded_y", "statistic", "pvalue", "reason"],
                [[setting_label(p.setting), p.kind, p.x.algorithm, p.y.algorithm,
                  p.x.times.size, p.y.times.size, p.x.succeeded, p.y.succeeded,
                  _num(p.test.statistic), _num(p.test.pvalue), p.test.reason]
                 for p in pairs])


__all__: Sequence[str] = [
    "KINDS", "KaplanMeier", "LogRank", "PairRow", "SurvivalRow", "eval_first_success",
    "first_crossing", "first_successes", "kaplan_meier", "logrank", "logrank_csv",
    "logrank_markdown", "logrank_pairs", "survival", "survival_csv", "survival_markdown",
    "train_first_success",
]
