"""The model registry: the VDR-TCA is its first entry, files and commands carry a model's id, and
files written before the registry load as the VDR-TCA."""

from __future__ import annotations

import json

import pytest

from engine import cli, models, units
from engine.files import codecs, strict
from engine.files.presets import preset_text, read_preset
from engine.models import MODEL_FIELDS, ModelParameters
from engine.schema import ParameterError


def test_the_vdr_tca_is_registered_with_its_schema():
    m = models.get("vdr-tca")
    assert models.DEFAULT_MODEL == m.id and list(models.MODELS)[0] == "vdr-tca"
    assert m.fields is MODEL_FIELDS and m.parameters is ModelParameters
    assert (m.cell_length_m, m.time_step_s) == (units.CELL_LENGTH_M, units.TIME_STEP_S)
    assert "Phys. Rev. E 70, 016101" in m.citation
    assert m.rule is None  # its own kernel, engine.kernels.vdr
    assert models.of(ModelParameters.create(10, vehicles=2)) is m
    with pytest.raises(ParameterError) as info:
        models.get("nagel-schreckenberg-2")
    assert info.value.name == "model" and "known: vdr-tca, ca184," in info.value.reason


def test_every_zoo_entry_names_a_rule_with_a_code_a_kernel_branch_its_slots_and_a_twin():
    """The zoo is linked by names: an entry's rule (engine.models.zoo) is a row of
    engine.kernels.layout.RULES, whose code the kernel's dispatch tests as RULE_<NAME>, whose slots
    are exactly the names the entry's vector gives, and which the pure-Python twin steps."""
    import inspect

    from engine.kernels import layout, zoo, zoo_naive

    dispatch = inspect.getsource(zoo._rule_step.py_func)
    codes = [rule.code for rule in layout.RULES.values()]
    assert len(set(codes)) == len(codes)  # one branch per code
    used = set()
    for m in models.ZOO:
        assert m.rule in layout.RULES, m.id
        rule = layout.RULES[m.rule]
        constant = "RULE_" + m.rule.upper().replace("-", "_")
        assert getattr(zoo, constant) == rule.code, m.id
        assert f"rule == {constant}" in dispatch, m.id
        assert set(m.vector(m.create(vehicles=1))) == set(rule.slots), m.id
        assert m.rule in zoo_naive.STEPPED, m.id
        used.add(m.rule)
    # every rule is some entry's, but the VDR-TCA's copy, which runs it on a road
    assert set(layout.RULES) - used == {"vdr"} and "rule == RULE_VDR" in dispatch


def test_parameters_in_files_carry_the_model_and_old_files_are_the_vdr_tcas():
    p = ModelParameters.create(50, vehicles=10, p0=0.5, p=0.2, seed=3)
    d = codecs.params_to_dict(p)
    assert d["model"] == "vdr-tca"
    assert codecs.params_from_dict(d) == p
    old = {k: v for k, v in d.items() if k != "model"}  # written by 0.3 and before
    assert codecs.params_from_dict(old) == p
    with pytest.raises(strict.FileFormatError, match=r"^parameters\.model: unknown model 'x'"):
        codecs.params_from_dict({**d, "model": "x"})
    preset = json.loads(preset_text("live", params=p, transient=5))
    assert preset["parameters"]["model"] == "vdr-tca"
    assert read_preset(json.dumps(preset))["params"] == p


def test_the_command_line_takes_a_model(tmp_path, capsys):
    out = tmp_path / "x.csv"
    assert cli.main(["run", "--model", "vdr-tca", "--density", "0.2", "--steps", "5", "--out", str(out)]) == 0
    assert json.loads(out.with_suffix(".json").read_text())["parameters"]["model"] == "vdr-tca"
    assert cli.main(["run", "--model", "x", "--density", "0.2", "--out", str(tmp_path / "y.csv")]) == 2
    assert capsys.readouterr().err.startswith(
        "vdr-tca: error: --model: unknown model 'x'; known: vdr-tca, ca184"
    )


def test_vdr_tca_models_lists_each_model_with_its_parameters(capsys):
    assert cli.main(["models"]) == 0
    out = capsys.readouterr().out
    flat = " ".join(out.split())  # (lines are wrapped)
    for m in models.MODELS.values():
        assert out.startswith(f"{m.id}: {m.name}") or f"\n{m.id}: {m.name}" in out
        assert " ".join(m.citation.split()) in flat
        for f in m.fields:
            assert f"    {f.option}" in out and " ".join(f.help().split()) in flat, f.name


def test_every_zoo_model_round_trips_through_files_and_converts():
    for m in models.MODELS.values():
        p = m.create(vehicles=3, seed=4)
        d = codecs.params_to_dict(p)
        assert d["model"] == m.id and codecs.params_from_dict(d) == p
        assert models.of(p) is m and models.convert(p, m.id) is p
    stca = models.get("stca").create(200, vehicles=40, p=0.3, init="jam", seed=2)
    vdr = models.convert(stca, "vdr-tca")
    assert (vdr.cells, vdr.vehicles, vdr.p, vdr.p0, vdr.init, vdr.seed) == (200, 40, 0.3, 0.0, "jam", 2)
    assert models.convert(vdr, "bjh").p_s == models.get("bjh").fields["p_s"].default
    with pytest.raises(strict.FileFormatError, match=r"parameters\.p_s: must be a number in \[0, 1\]"):
        codecs.params_from_dict({**codecs.params_to_dict(models.convert(vdr, "bjh")), "p_s": 2})


def test_a_zoo_model_refuses_what_it_does_not_take(tmp_path, capsys):
    with pytest.raises(ParameterError, match="p0: is not a parameter of STCA"):
        models.get("stca").create(vehicles=3, p0=0.2)
    with pytest.raises(ParameterError, match="vmax: is 1 in CA-184"):
        models.get("ca184").create(vehicles=3, vmax=2)
    with pytest.raises(ParameterError, match=r"vehicles: at most K / 15 = 300 vehicles of 15 cells"):
        models.get("kkw").create(4500, vehicles=301)
    with pytest.raises(ParameterError, match=r"density: at most 1/15 = 0.0666667 for vehicles of 15 cells"):
        models.get("kkw").create(4500, density=0.5)
    out = str(tmp_path / "x.csv")
    assert cli.main(["run", "--model", "stca", "--density", "0.2", "--p0", "0.1", "--out", out]) == 2
    assert capsys.readouterr().err == (
        "vdr-tca: error: --p0: not a parameter of stca; it takes --cells, --vmax, --p, --init, --v0, --seed, --rng\n"
    )
    assert cli.main(["run", "--model", "stca", "--density", "0.2", "--p-ramp", "0:1", "--out", out]) == 2
    assert "--p-ramp: only the VDR-TCA's p follows a schedule" in capsys.readouterr().err


def test_a_family_cannot_mix_models_of_other_cells():
    """One ring and one density axis: STCA (7.5 m cells) and KKW (0.5 m, 15-cell vehicles) are
    refused together, naming both; models of the same cells sweep together."""
    from engine.measure.measurement import Measurement
    from engine.sweep.spec import SweepSpec, parse_families

    base = models.get("stca").create(300, vehicles=0)
    with pytest.raises(ParameterError, match="KKW's cells .* and STCA's .* cannot share one ring") as info:
        SweepSpec(base, (10, 20), Measurement(), curves=parse_families(["model=stca,kkw"]))
    assert info.value.name == "curves"
    spec = SweepSpec(base, (10, 20), Measurement(), curves=parse_families(["model=stca,bjh,vdr-tca"]))
    assert [models.of(spec.curve_params(c)).id for c in range(3)] == ["stca", "bjh", "vdr-tca"]


def test_a_family_over_models_runs_each_at_its_own_defaults_for_what_was_not_given():
    """Issue 21, item 2: from the VDR-TCA's defaults (p = 1), ``model=stca,vdr-tca,bjh`` ran STCA
    and BJH at p = 1 too (flat at q = 0). Each other model now runs at its own p unless p was
    given; the base's own model keeps the base's values; a curve's own p stays."""
    from engine.measure.measurement import Measurement
    from engine.sweep.spec import SweepSpec, parse_families, with_model_defaults

    base = models.get("vdr-tca").create(300, vehicles=0)
    spec = SweepSpec(base, (30,), Measurement(), curves=with_model_defaults(parse_families(["model=stca,vdr-tca,bjh"]), base, ()))
    p = {models.of(spec.curve_params(c)).id: spec.curve_params(c).p for c in range(3)}
    assert p == {"stca": models.get("stca").fields["p"].default, "vdr-tca": 1.0, "bjh": models.get("bjh").fields["p"].default}
    assert p["stca"] == 0.1 and [c.label for c in spec.curves] == ["model=stca", "model=vdr-tca", "model=bjh"]
    typed = base.with_changes(p=0.3)  # p given: every model takes it
    curves = with_model_defaults(parse_families(["model=stca,bjh"]), typed, {"p"})
    assert [SweepSpec(typed, (30,), Measurement(), curves=curves).curve_params(c).p for c in range(2)] == [0.3, 0.3]
    curves = with_model_defaults(parse_families(["model=stca,bjh", "p=0.2,0.4"]), base, ())
    assert [dict(c.changes)["p"] for c in curves] == [0.2, 0.4, 0.2, 0.4]  # the family's own p
    kkw = models.get("kkw")  # a model of the zoo: its own p and p0 (not a VDR-CC's p0 = 0.5)
    own = models.own_defaults(models.get("vdr-cc").create(300, vehicles=0), "kkw")
    assert own["p"] == kkw.fields["p"].default == 0.04 and own["p0"] == kkw.fields["p0"].default == 0.425
    assert models.own_defaults(base, "vdr-tca") == {}


def test_the_cli_family_over_models_uses_each_models_defaults(tmp_path):
    import numpy as np

    out = tmp_path / "f.csv"
    args = ["sweep", "--vehicles", "30", "--steps", "50", "--transient", "0", "--family", "model=stca,bjh", "--out", str(out)]
    assert cli.main(args) == 0
    assert np.genfromtxt(out, names=True, delimiter=",", dtype=None, encoding=None)["p"].tolist() == [0.1, 0.1]
    assert cli.main([*args, "--p", "0.7"]) == 0  # given: the user's
    assert np.genfromtxt(out, names=True, delimiter=",", dtype=None, encoding=None)["p"].tolist() == [0.7, 0.7]


def test_an_option_written_with_underscores_is_pointed_to_its_name(tmp_path, capsys):
    out = str(tmp_path / "x.csv")
    assert cli.main(["run", "--model", "bjh", "--p_s", "0.3", "--density", "0.2", "--out", out]) == 2
    assert capsys.readouterr().err == "vdr-tca: error: --p_s: unknown option; did you mean --p-s?\n"
