"""The documentation's generated pages, written at the start of every build from the code, so
they cannot drift from it:

- ``reference/cli.md``: every command's ``--help``, ``vdr-tca``'s (one section per row of
  ``engine.cli.COMMANDS``) and the app's (``vdrgui``, ``vdrgui figure``, ``vdrgui phase-figure``),
  captured from the programs' own parsers;
- ``reference/engine-api.txt``: the API reference of the engine's public face, one autodoc entry
  per name of ``engine._API`` (reST, included by ``api.md``);
- ``reference/models/index.md`` and ``reference/models/<id>.md``: one page per model of
  ``engine.models.registry.MODELS`` (its rules, parameters with ranges, defaults and units from
  its schema, sources, what its definition was checked against and what the tests check).

The folder ``docs/reference/`` is the build's (git ignores it); a file is rewritten only when its
text changed, so an unchanged page is not rebuilt.
"""

from __future__ import annotations

import contextlib
import io
import os
import re
from pathlib import Path

REFERENCE = "reference"
#: argparse wraps its help to the terminal's width: the pages' width, whatever the terminal.
HELP_COLUMNS = "100"


def _help(main, argv) -> str:
    """What ``main(argv + ["--help"])`` prints (its parser's help), at :data:`HELP_COLUMNS`."""
    out = io.StringIO()
    before = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = HELP_COLUMNS
    try:
        with contextlib.redirect_stdout(out), contextlib.suppress(SystemExit):
            main([*argv, "--help"])
    finally:
        if before is None:
            del os.environ["COLUMNS"]
        else:
            os.environ["COLUMNS"] = before
    text = out.getvalue().rstrip()
    if not text.startswith("usage:"):
        raise RuntimeError(f"{argv}: --help printed no usage: {text[:200]!r}")
    return text


def _fence(text: str) -> str:
    fence = "````" if "```" in text else "```"
    return f"{fence}text\n{text}\n{fence}\n"


def cli_page() -> str:
    """The command line's reference: every command's ``--help``."""
    from engine import cli
    from vdrgui import app, figures

    parts = [
        "# Command-line reference\n",
        "Every command's `--help`, as the programs print it (this page is generated from their parsers "
        "when the documentation is built). Examples and what the outputs hold: [The command line](../cli.md).\n",
        "## `vdr-tca`\n",
        _fence(_help(cli.main, [])),
    ]
    for name, command in cli.COMMANDS.items():
        parts += [f"### `vdr-tca {name}`\n", f"{_cap(command.help)}.\n",
                  _fence(_help(cli.main, [name]))]
    parts += [
        "## `vdrgui`\n",
        _fence(_help(app.main, [])),
        "### `vdrgui figure`\n",
        _fence(_help(figures.main, [])),
        "### `vdrgui phase-figure`\n",
        _fence(_help(figures.phase_main, [])),
    ]
    return "\n".join(parts)


def engine_api() -> str:
    """The autodoc entries (reST, for an ``eval-rst`` block) of ``engine``'s public names
    (``engine._API``, ``warm_up``), in its order, each under the name a script imports it by
    (``engine.run``)."""
    import importlib
    import inspect

    import engine

    out = []
    for name, module in engine._API.items():
        obj = getattr(importlib.import_module(module), name)
        what = "autoclass" if inspect.isclass(obj) else "autofunction"
        out += [f".. {what}:: engine.{name}", ""]
    out += [".. autofunction:: engine.warm_up", ""]
    return "\n".join(out)


# -- the models' pages -------------------------------------------------------------------------


def _cell(text) -> str:
    """``text`` for a Markdown table's cell."""
    return str(text).replace("|", "\\|").replace("\n", " ")


def _cap(text: str) -> str:
    return text[:1].upper() + text[1:]


def _value(field, value) -> str:
    if value is None:
        return "—"
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


def _range(field) -> str:
    if field.type == "choice":
        labels = field.choice_labels or field.choices
        return ", ".join(
            f"`{c}`" + (f" ({lab})" if lab != c else "") for c, lab in zip(field.choices, labels, strict=True)
        )
    if field.type == "int" and field.lo is not None:
        return f"integer in [{field.lo}, {field.hi}]"
    return field.range_text().removeprefix("a ").removeprefix("an ")


def parameters_table(model) -> str:
    """The model's parameters from its schema: name and option, default, range and unit, what it
    is (and whether a change applies to a live run at once)."""
    rows = ["| parameter | default | range | what it is |", "|---|---|---|---|"]
    for f in model.fields:
        if f.name in model.fixed:
            continue
        default = "required" if f.required and f.default is None else _value(f, f.default)
        if f.name == "density":
            default = f"{default} (or N)"
        elif f.name == "vehicles":
            default = "— (or k)"
        name = f"`{f.name}`" + (f" (`{f.option}`)" if f.option else "")
        span = _range(f) + (f" {f.unit}" if f.unit else "")
        what = _cap(f.tip)
        what += "; applies at once to a live run" if f.live else ""
        rows.append("| " + " | ".join(_cell(x) for x in (name, default, span, what)) + " |")
    return "\n".join(rows) + "\n"


def _ensemble(model) -> str:
    """Whether the ensemble kernel runs ``model`` at its defaults, and why not."""
    from engine.ensemble import words

    params = model.create(vehicles=1)
    if words.lane_rule(params) is not None:
        return "runs on it (`--kernel ensemble`, and `auto` where a word pays)"
    why = words.NOT_ON_THE_ENSEMBLE.get(model.rule, "is not one of its rules")
    return f"not on it: it {why}"


def model_page(model) -> str:
    """One model's page, from its registry entry."""
    from engine.models.registry import MODELS

    own = [f for f in model.own if f not in model.fixed]
    fixed = ", ".join(f"{k} = {v}" for k, v in model.fixed.items())
    vehicle = f"{model.length} cells ({model.length * model.cell_length_m:g} m)" if model.length > 1 else "1 cell"
    first = next(iter(MODELS))
    lines = [
        f"# {model.name}\n",
        f"**{_cap(model.title)}.** Id `{model.id}`"
        + (" (the default model)" if model.id == first else "")
        + f": `vdr-tca run --model {model.id}`, the app's *Model* list, "
        + f'`lab.sweep("{model.id}", ...)`.\n',
        *([f"A plugin's model: the installed package `{model.package}` adds it (entry-point group "
           "`vdr_tca.models`).\n"] if getattr(model, "package", "") else []),
        "## Rules\n",
        f"{_cap(model.update)}.\n",
    ]
    if model.cases:
        lines.append("The inspector names each vehicle's step by its case: " + "; ".join(
            f"{i + 1}. {c}" for i, c in enumerate(model.cases)) + ".\n")
    lines += [
        f"- **Cell length ΔX** {model.cell_length_m:g} m, **time step ΔT** {model.time_step_s:g} s; "
        f"**a vehicle** {vehicle}.",
        "- **Update**: "
        + ("sequential: vehicles move one after another within a step." if model.sequential
           else "parallel: every vehicle reads the state at t."),
        f"- **Own parameters**: {', '.join(f'`{n}`' for n in own) or 'none'}"
        + (f"; **fixed**: {fixed}." if fixed else "."),
        "- **Traffic light and slow zone**: "
        + ("it takes them." if model.bottlenecks else "not taken (its rule uses the gap beyond a bound on the speed)."),
        f"- **Ensemble kernel**: {_ensemble(model)}.",
        "",
        "## Parameters\n",
        "From its schema: the docks' rows, the command line's options and the notebook API's keywords "
        "are made from these fields. A value changed while the model runs live takes effect on Reset, "
        "unless it says it applies at once.\n",
        parameters_table(model),
        "## Sources\n",
        f"{model.citation}.\n",
        f"**Checked against:** {model.provenance or '—'}.\n",
        "## What was checked\n",
        ("A plugin's model is checked by its package's own tests with `engine.testing.check_model`: its "
         "kernel against its pure-Python twin bit for bit, the invariants, two runs of one seed alike, the "
         "laws it declares and its exact chain on a tiny ring.\n") if getattr(model, "package", "") else
        "Every model: its kernel against its pure-Python twin bit for bit on both random streams, at "
        "densities and parameters that make every branch fire; the invariants (vehicles and their order "
        "kept, 0 ≤ v ≤ vmax, no collision, the gaps adding up to K − N·length, the flow the distance "
        "travelled); the inspector's detailed step the same step; its kernel against its exact Markov "
        "chain on tiny rings (a deterministic model: its exact cycle; `engine.oracle`). See [the "
        "models](../../models.md#how-the-models-are-checked).\n",
    ]
    if model.checks:
        lines.append(f"For {model.name} in particular:\n")
        lines += [f"- {c}" for c in model.checks]
        lines.append("")
    laws = getattr(getattr(model, "plugin", None), "laws", ())
    if laws:
        lines.append("The exact laws its plugin declares, which `engine.testing.check_model` checks:\n")
        lines += [
            f"- {law.name} ({'exactly' if law.exact else 'within 4 standard errors'}; at "
            + ", ".join(f"{k} = {v}" for k, v in law.values.items()) + ")"
            for law in laws
        ]
        lines.append("")
    return "\n".join(lines)


def models_index() -> str:
    from engine.models.registry import MODELS

    lines = [
        "# Every model\n",
        "One page per model of the registry (`engine.models.registry.MODELS`), generated from its entry "
        "when the documentation is built. What the models share, their table and their rules in prose: "
        "[The models](../../models.md).\n",
        "| id | model | what it is | cell, vehicle |",
        "|---|---|---|---|",
    ]
    for m in MODELS.values():
        lines.append(
            f"| [`{m.id}`]({m.id}.md) | {_cell(m.name)} | {_cell(m.title)} | {m.cell_length_m:g} m, "
            f"{m.length} cell{'s' if m.length > 1 else ''} |"
        )
    lines += ["", "```{toctree}", ":hidden:", "", *MODELS, "```", ""]
    return "\n".join(lines)


def pages() -> dict[str, str]:
    """Every generated page: its path under docs/ -> its text."""
    from engine.models.registry import MODELS

    out = {
        f"{REFERENCE}/cli.md": cli_page(),
        f"{REFERENCE}/engine-api.txt": engine_api(),
        f"{REFERENCE}/models/index.md": models_index(),
    }
    for m in MODELS.values():
        out[f"{REFERENCE}/models/{m.id}.md"] = model_page(m)
    return out


def write_pages(srcdir: Path) -> list[Path]:
    """Write :func:`pages` under ``srcdir``, each only if its text changed; remove the generated
    pages no longer made (a model gone). Returns the files written."""
    made = pages()
    root = srcdir / REFERENCE
    for old in [p for p in root.rglob("*") if p.is_file()] if root.exists() else ():
        if str(old.relative_to(srcdir)) not in made:
            old.unlink()
    written = []
    for rel, text in made.items():
        path = srcdir / rel
        if not path.exists() or path.read_text(encoding="utf-8") != text:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text, encoding="utf-8")
            written.append(path)
    return written


_SECTIONS = ("Attributes", "Parameters", "Other Parameters")
_GROUPED = re.compile(r"^[A-Za-z_]\w*(\s*,\s*[A-Za-z_]\w*)+\s*(:.*)?$")
_PAIRS = re.compile(r",\s+(?=[A-Za-z_]\w*\s+:\s)")


def split_grouped_names(lines: list[str]) -> list[str]:
    """numpydoc's grouped entries, one per name, in the Attributes and Parameters sections:
    ``a, b : int`` (and ``a : int, b : float``) with their description become an entry each,
    which napoleon's fields render as separate names (it would render ``a, b`` as one)."""
    out, section, i = [], None, 0
    while i < len(lines):
        line = lines[i]
        if i + 1 < len(lines) and set(lines[i + 1].strip()) == {"-"} and line.strip():
            section = line.strip()
            out += [line, lines[i + 1]]
            i += 2
            continue
        head = line.strip()
        if section in _SECTIONS and line == line.lstrip() and head:
            entries = None
            if _GROUPED.match(head):
                names, _, kind = head.partition(":")
                entries = [f"{n.strip()} :{kind}" if kind else n.strip() for n in names.split(",")]
            elif " : " in head and _PAIRS.search(head):
                entries = _PAIRS.split(head)
            if entries:
                body = []
                i += 1
                while i < len(lines) and (not lines[i].strip() or lines[i] != lines[i].lstrip()):
                    body.append(lines[i])
                    i += 1
                while body and not body[-1].strip():
                    body.pop()
                for entry in entries:
                    out += [entry, *body]
                out.append("")
                continue
        out.append(line)
        i += 1
    return out


def _on_docstring(app, what, name, obj, options, lines) -> None:
    lines[:] = split_grouped_names(lines)


def _on_builder_inited(app) -> None:
    write_pages(Path(app.srcdir))


def setup(app):
    app.connect("builder-inited", _on_builder_inited)
    app.connect("autodoc-process-docstring", _on_docstring, priority=100)  # before napoleon
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}
