"""The model registry: the VDR-TCA is its first entry, files and commands carry a model's id, and
files written before the registry load as the VDR-TCA."""

from __future__ import annotations

import json

import pytest

from engine import cli, formats, models, units
from engine.parameters import MODEL_FIELDS, ModelParameters
from engine.presets import preset_text, read_preset
from engine.schema import ParameterError


def test_the_vdr_tca_is_registered_with_its_schema_kernels_and_twin():
    m = models.get("vdr-tca")
    assert models.DEFAULT_MODEL == m.id and list(models.MODELS) == ["vdr-tca"]
    assert m.fields is MODEL_FIELDS and m.parameters is ModelParameters
    assert (m.cell_length_m, m.time_step_s) == (units.CELL_LENGTH_M, units.TIME_STEP_S)
    assert "Phys. Rev. E 70, 016101" in m.citation
    kernels, naive = m.kernel_module(), m.naive_module()
    assert callable(kernels.advance) and callable(naive.step)
    assert models.of(ModelParameters.create(10, vehicles=2)) is m
    with pytest.raises(ParameterError) as info:
        models.get("nagel-schreckenberg-2")
    assert info.value.name == "model" and "known: vdr-tca" in info.value.reason


def test_parameters_in_files_carry_the_model_and_old_files_are_the_vdr_tcas():
    p = ModelParameters.create(50, vehicles=10, p0=0.5, p=0.2, seed=3)
    d = formats.params_to_dict(p)
    assert d["model"] == "vdr-tca"
    assert formats.params_from_dict(d) == p
    old = {k: v for k, v in d.items() if k != "model"}  # written by 0.3 and before
    assert formats.params_from_dict(old) == p
    with pytest.raises(formats.FileFormatError, match=r"^parameters\.model: unknown model 'x'"):
        formats.params_from_dict({**d, "model": "x"})
    preset = json.loads(preset_text("live", params=p, transient=5))
    assert preset["parameters"]["model"] == "vdr-tca"
    assert read_preset(json.dumps(preset))["params"] == p


def test_the_command_line_takes_a_model(tmp_path, capsys):
    out = tmp_path / "x.csv"
    assert cli.main(["run", "--model", "vdr-tca", "--density", "0.2", "--steps", "5", "--out", str(out)]) == 0
    assert json.loads(out.with_suffix(".json").read_text())["parameters"]["model"] == "vdr-tca"
    assert cli.main(["run", "--model", "x", "--density", "0.2", "--out", str(tmp_path / "y.csv")]) == 2
    assert capsys.readouterr().err.startswith("vdr-tca: error: --model: unknown model 'x'; known: vdr-tca")


def test_vdr_tca_models_lists_each_model_with_its_parameters(capsys):
    assert cli.main(["models"]) == 0
    out = capsys.readouterr().out
    flat = " ".join(out.split())  # (lines are wrapped)
    for m in models.MODELS.values():
        assert out.startswith(f"{m.id}: {m.name}") or f"\n{m.id}: {m.name}" in out
        assert " ".join(m.citation.split()) in flat
        for f in m.fields:
            assert f"    {f.option}" in out and " ".join(f.help().split()) in flat, f.name
