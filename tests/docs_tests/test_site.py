"""The documentation site builds warning-free (``sphinx-build -W``), its gallery's notebooks
executed at a reduced scale (``VDR_DOCS_QUICK=1``), and holds the pages generated from the code:
one page per model of the registry with its parameters, the command line's reference, the API
reference of the notebook API, and every gallery page with an output image."""

import html
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from engine.cli import COMMANDS
from engine.models.registry import MODELS

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.xdist_group("docs-site")  # one build, on one worker


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    """The site built as scripts/build-docs.sh --quick builds it, into a temporary folder."""
    out = tmp_path_factory.mktemp("site")
    env = {**os.environ, "VDR_DOCS_QUICK": "1", "QT_QPA_PLATFORM": "offscreen", "PYTHONWARNINGS": ""}
    env["VDRGUI_SETTINGS"] = str(out / "settings.ini")
    proc = subprocess.run(
        [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-b", "html", "-q",
         "-d", str(out / "doctrees"), str(ROOT / "docs"), str(out / "html")],
        env=env, capture_output=True, text=True, timeout=900,
    )  # fmt: skip
    assert proc.returncode == 0, (proc.stderr or proc.stdout)[-6000:]
    return out / "html"


def _text(path: Path) -> str:
    """A page's text, its tags dropped, its typographic quotes plain and its whitespace collapsed."""
    text = html.unescape(re.sub(r"<[^>]+>", "", path.read_text(encoding="utf-8")))
    return _plain(text.replace("\u2019", "'").replace("\u201c", '"').replace("\u201d", '"'))


def _plain(text: str) -> str:
    return " ".join(text.split())


def test_every_model_has_its_page_with_its_parameters(site):
    for model in MODELS.values():
        page = site / "reference" / "models" / f"{model.id}.html"
        assert page.exists(), model.id
        text = _text(page)
        assert model.name in text and model.citation.split(",")[0] in text, model.id
        for field in model.fields:
            if field.name not in model.fixed:
                assert field.name in text and (not field.option or field.option in text), (model.id, field.name)
        for check in model.checks:
            assert _plain(check) in text, (model.id, check)
    index = _text(site / "reference" / "models" / "index.html")
    assert all(m.id in index for m in MODELS.values())


def test_the_command_line_reference_is_every_commands_help(site):
    text = _text(site / "reference" / "cli.html")
    for name in COMMANDS:
        assert f"usage: vdr-tca {name}" in text, name
    for program in ("usage: vdrgui ", "usage: vdrgui figure", "usage: vdrgui phase-figure"):
        assert program in text


def test_the_api_reference_documents_the_notebook_api_and_the_public_names(site):
    page = (site / "api.html").read_text(encoding="utf-8")
    import engine

    for name in ("engine.lab.sweep", "engine.lab.run", "engine.lab.phase", "engine.lab.experiment",
                 "vdrgui.notebook.figure", "engine.testing.check_model", "engine.models.plugins.PluginModel", *(f"engine.{name}" for name in engine._API)):
        assert f'id="{name}"' in page, name  # fmt: skip


def test_every_gallery_page_shows_an_output_image(site):
    sources = sorted(p.stem for p in (ROOT / "docs" / "gallery").glob("*.md") if p.stem != "index")
    assert len(sources) >= 6, sources
    for stem in sources:
        page = (site / "gallery" / f"{stem}.html").read_text(encoding="utf-8")
        # each cell's output: from its cell_output div to the next cell
        outputs = [part.split('<div class="cell ', 1)[0] for part in page.split('class="cell_output')[1:]]
        assert any(re.search(r'<img [^>]*src="\.\./_images/', o) for o in outputs), f"{stem}: no output image"
        assert "Traceback" not in page, stem
        # nothing on stderr: no warning, no progress bar (the pages are built unattended)
        stderr = re.findall(r'class="output stderr.*?</pre>', page, re.S)
        assert not stderr, (stem, [html.unescape(re.sub(r"<[^>]+>", "", e))[:300] for e in stderr])
