"""The speed benchmark runs end to end in its tiny mode (no thresholds: timings are not tests)."""

import importlib
import json
import math
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _load():
    # Imported by name (not from a file spec) so that the spawned workers can unpickle it.
    if str(ROOT) not in sys.path:
        sys.path.insert(0, str(ROOT))
    return importlib.import_module("benchmarks.speed")


def test_update_flops_by_hand():
    speed = _load()
    # SAC, obs 1, act 1, hidden (2,), batch 1, E = 2. Per layer and pass 2 * in * out:
    # actor 1->2 (4), 2->2 (8): 12; critic 2->2 (8), 2->1 (4): 12 per member, 24 for E = 2.
    # target: actor 12 + critics 24; critic step: 24 fwd + 24 weight grads + 8 input grads
    # (layer 2 only); actor: 12 fwd + 12 weight grads + 8 input grads, critics at a ~ pi
    # 24 fwd + 24 input grads. Total 36 + 56 + 32 + 48 = 172.
    assert speed.update_flops("sac", 1, 1, hidden=(2,), batch=1) == 172


def test_tiny_benchmark_runs(tmp_path):
    speed = _load()
    out = tmp_path / "speed.json"
    result = speed.main(["--tiny", "--out", str(out)])
    data = json.loads(out.read_text())
    rows = {r["algo"]: r for r in data["summary"]["rows"]}
    expected = set(speed.OVDE_ALGOS)
    if speed.sb3_available():
        expected |= set(speed.SB3_ALGOS)
    assert set(rows) == expected
    for r in rows.values():
        assert r["median"] > 0 and math.isfinite(r["ms_per_step"]) and r["peak_rss_mb"] > 0
        assert r["replay_mb"] > 0
    assert result["meta"]["matmul_gflops"] > 0
    assert "| env | algo |" in speed.markdown(result)


def test_write_docs_keeps_the_handwritten_part(tmp_path):
    speed = _load()
    doc = tmp_path / "b.md"
    doc.write_text(f"# B\n\nintro\n\n{speed.BEGIN}\nold\n{speed.END}\n\nnotes\n")
    speed.write_docs("new table\n", doc)
    text = doc.read_text()
    assert "intro" in text and "notes" in text and "new table" in text and "old" not in text


if __name__ == "__main__":  # pragma: no cover
    pytest.main([__file__])
