"""Every picture in docs/ is made by scripts/make-gallery.sh from the current code: no picture
the script does not make (an orphan from an older run), none it makes that docs/ lacks."""

import re
from pathlib import Path

from engine import experiments

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = (ROOT / "scripts" / "make-gallery.sh").read_text()


def test_the_gallery_script_makes_every_picture_in_docs():
    assert 'figure --all' in SCRIPT  # every figure of engine.experiments, into docs/figures
    made = {f"figures/{name}.png" for name in experiments.EXPERIMENTS}
    made |= {f"figures/{name}" for name in re.findall(r'"\$docs/figures/([\w.-]+\.png)"', SCRIPT)}
    made |= {f"{name}.png" for name in re.findall(r"^shot ([\w-]+) ", SCRIPT, re.M)}
    made |= set(re.findall(r'"([\w-]+\.png)"\)', SCRIPT))  # the in-process shots
    docs = ROOT / "docs"
    present = {str(p.relative_to(docs)) for p in [*docs.glob("*.png"), *(docs / "figures").iterdir()]}
    assert present == made, (sorted(present - made), sorted(made - present))


def test_every_picture_the_docs_show_is_in_the_gallery():
    shown = set()
    for doc in [ROOT / "README.md", *(ROOT / "docs").glob("*.md")]:
        base = "" if doc.name == "README.md" else "docs/"
        shown |= {base + p for p in re.findall(r"\]\(((?:docs/)?(?:figures/)?[\w-]+\.png)\)", doc.read_text())}
    assert shown and all((ROOT / p).exists() for p in shown), sorted(p for p in shown if not (ROOT / p).exists())
