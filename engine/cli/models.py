"""``vdr-tca models``: the registry listed, each model with its parameters as options."""

from __future__ import annotations

import argparse

from engine import models


def add_arguments(p: argparse.ArgumentParser) -> None:
    """(No options.)"""


def run(args, argv) -> None:
    """Every model of the registry: what it is, where it comes from, and its parameters as
    ``--model ID`` takes them (each option with its range and default); a plugin's model says so
    with its package, and each plugin kept out is listed last with why (engine.models.plugins)."""
    import textwrap

    def para(text: str, indent: str) -> None:
        print(textwrap.fill(text, 100, initial_indent=indent, subsequent_indent=indent, break_on_hyphens=False))

    for m in models.MODELS.values():
        plugin = f" [plugin, from the package {m.package}]" if m.plugin is not None else ""
        print(f"{m.id}: {m.name}, the {m.title}{plugin}")
        para(m.citation, "  ")
        para(f"update: {m.update}", "  ")
        vehicle = f", a vehicle {m.length} cells" if m.length > 1 else ""
        print(f"  a cell is {m.cell_length_m:g} m{vehicle}, a step {m.time_step_s:g} s")
        if m.provenance:
            para(f"checked against: {m.provenance}", "  ")
        print("  parameters:" + "".join(f" ({name} = {value}, fixed)" for name, value in m.fixed.items()))
        for f in m.fields:
            print(f"    {f.option} {f.metavar or '|'.join(f.choices) or f.name.upper()}")
            count = "; run takes this or the other count, sweeps a list of counts" if f.required else ""
            para(f.help() + count, "        ")
    for s in models.skipped_plugins():
        print(f"skipped: {s.message()}")
