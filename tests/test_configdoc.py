"""docs/config.md lists every config field with a docstring and is current."""

import dataclasses
from pathlib import Path

from ovde.config import Config, OACConfig, OVDConfig, RNDConfig
from ovde.configdoc import field_docs, markdown

ROOT = Path(__file__).resolve().parent.parent


def test_every_field_is_documented():
    for cls in (Config, OVDConfig, OACConfig, RNDConfig):
        docs = field_docs(cls)
        missing = [f.name for f in dataclasses.fields(cls)
                   if f.name not in docs and f.name not in ("ovd", "oac", "rnd")]
        assert not missing, f"{cls.__name__} fields without a docstring: {missing}"


def test_docs_config_md_is_current():
    on_disk = (ROOT / "docs" / "config.md").read_text()
    assert on_disk == markdown(), "run `python -m ovde.configdoc > docs/config.md`"
