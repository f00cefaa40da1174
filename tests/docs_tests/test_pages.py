"""What the documentation's generated pages are made from, without building the site: every
model's declared checks cite tests that exist, and numpydoc's grouped names become one field each
(docs/_ext/vdr_docs.py)."""

import re
import sys
from pathlib import Path

from engine.models.registry import MODELS

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "docs" / "_ext"))

import vdr_docs  # noqa: E402


def test_every_models_checks_cite_tests_that_exist():
    cited = 0
    for model in MODELS.values():
        for check in model.checks:
            paths = re.findall(r"tests/[\w/]+(?:\.py|/)", check)
            assert paths, (model.id, check)  # each says where it is checked
            for path in paths:
                assert (ROOT / path).exists(), (model.id, path)
            cited += 1
    assert cited >= len([m for m in MODELS.values() if m.checks]) > 0


def test_a_models_page_holds_its_schema_and_its_checks():
    model = MODELS["kkw"]
    page = vdr_docs.model_page(model)
    for field in model.fields:
        assert f"`{field.name}`" in page and f"`{field.option}`" in page
    assert all(check in page for check in model.checks) and model.citation in page


def test_grouped_names_become_one_field_each():
    doc = [
        "Attributes",
        "----------",
        "id, name : str",
        "    As the registry's.",
        "speed_counts : int64[C, P, 6], space_counts : int64[C, P, 11]",
        "    Class counts.",
        "cells, vehicles",
        "    As ModelParameters.",
        "",
        "Notes",
        "-----",
        "a, b stay as they are here.",
    ]
    assert vdr_docs.split_grouped_names(doc) == [
        "Attributes",
        "----------",
        "id : str",
        "    As the registry's.",
        "name : str",
        "    As the registry's.",
        "",
        "speed_counts : int64[C, P, 6]",
        "    Class counts.",
        "space_counts : int64[C, P, 11]",
        "    Class counts.",
        "",
        "cells",
        "    As ModelParameters.",
        "vehicles",
        "    As ModelParameters.",
        "",
        "Notes",
        "-----",
        "a, b stay as they are here.",
    ]


def test_the_readme_is_short_and_its_links_lead_somewhere():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert len(readme.splitlines()) <= 150
    links = re.findall(r"\]\(([^)#]+)(?:#[^)]*)?\)", readme)
    assert links and all((ROOT / link).exists() for link in links), [x for x in links if not (ROOT / x).exists()]
    for command in ("./run.sh", "./test.sh", "scripts/build-docs.sh"):
        assert command in readme and (ROOT / command).exists(), command
