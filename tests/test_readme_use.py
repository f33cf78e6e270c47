"""The README's Python example and its "Use a trained agent" blocks run as written (the
training budget shrunk, below), and the paper is cited where a reader can open it."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import yaml

from ovde.cli import main

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / "README.md").read_text()

SHRINK = {"total_steps=5_000": "total_steps=300", "learning_starts=1_000": "learning_starts=100"}
"""The example trains 5,000 steps (about a minute on 2 cores); the test trains 300, the rest of
the block unchanged."""


def _section(title: str) -> str:
    return README.split(f"\n## {title}\n", 1)[1].split("\n## ", 1)[0]


def _blocks(text: str, lang: str) -> list[str]:
    return re.findall(rf"```{lang}\n(.*?)```", text, flags=re.S)


def test_the_python_example_and_the_use_blocks_run(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (train_block,) = _blocks(_section("Use"), "python")
    for old, new in SHRINK.items():
        assert old in train_block, old
        train_block = train_block.replace(old, new)
    exec(compile(train_block, "README.md (Use)", "exec"), {})
    assert re.search(r"^300 steps in \d+ s, last evaluation return -?\d+\.\d$",
                     capsys.readouterr().out, flags=re.M)

    use = _section("Use a trained agent")
    (py,) = _blocks(use, "python")
    namespace: dict[str, object] = {}
    exec(compile(py, "README.md (Use a trained agent)", "exec"), namespace)
    result = namespace["result"]
    assert len(result.returns) == 5 and (tmp_path / "runs/example/play.gif").stat().st_size > 0
    assert namespace["agent"].step == 300
    (bash,) = _blocks(use, "bash")
    for line in bash.strip().splitlines():
        argv = shlex.split(line)
        assert argv[0] == "ovde"
        assert main(argv[1:]) == 0, line
    assert (tmp_path / "runs/example/policy.pt").stat().st_size > 0


def test_the_paper_is_cited_by_title_venue_and_link():
    title = ("OVD-Explorer: Optimism Should Not Be the Sole Pursuit of Exploration in Noisy "
             "Environments")
    flat = " ".join(README.replace("**", "").replace("> ", "").split())
    assert title in flat and "AAAI 2024" in flat
    assert "https://arxiv.org/abs/2312.12145" in README
    assert "shared/" not in README  # a path only this team's machines have
    cff = yaml.safe_load((ROOT / "CITATION.cff").read_text())
    paper = cff["preferred-citation"]
    assert paper["title"] == title and paper["year"] == 2024
    assert paper["url"] == "https://arxiv.org/abs/2312.12145"
    assert [a["family-names"] for a in paper["authors"]][:2] == ["Liu", "Wang"]


def test_docs_use_is_linked_and_names_what_the_code_has():
    import ovde
    from ovde.agent import Agent, EvalResult

    assert "(docs/use.md)" in README
    use = (ROOT / "docs" / "use.md").read_text()
    for name in ("predict", "behaviour", "evaluate", "make_env"):
        assert f"`{name}(" in use and hasattr(Agent, name), name
    for field in ("returns", "lengths", "reached_goal", "video"):
        assert f"`{field}`" in use and field in EvalResult.__dataclass_fields__
    assert ovde.load is not None
