"""Results bit for bit those of 0.2.1: CSVs of a run, a sweep (two curves, two replicas) and a
histogram sweep on both random streams, made by 0.2.1 and kept in tests/golden/. A refactoring
that changes one byte of them changes a result (a column added since is checked and set aside)."""

from pathlib import Path

import pytest

from engine.cli import main

GOLDEN = Path(__file__).resolve().parents[1] / "golden"

COMMANDS = {
    "run": "run --cells 200 --density 0.25 --p0 0.5 --p 0.1 --seed 11 --transient 100 --steps 300",
    "sweep": "sweep --kernel scalar --cells 200 --densities 0.05:0.95:10 --family p=0.1,0.9 --replicas 2 --p0 0.5"
    " --seed 12 --transient 100 --steps 400",
    "hist": "histograms --kernel scalar --cells 200 --densities 0.1:0.7:4 --p0 0 --p 1 --seed 13 --transient 100 --steps 300",
}


@pytest.mark.parametrize("rng", ["fast", "reference"])
@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_outputs_are_those_of_0_2_1(tmp_path, capsys, name, rng):
    out = tmp_path / f"{name}-{rng}.csv"
    assert main([*COMMANDS[name].split(), "--rng", rng, "--out", str(out)]) == 0, capsys.readouterr().err
    text = out.read_bytes()
    if name == "sweep":  # 0.5 added the curve's model as the last column: all the VDR-TCA's here
        lines = text.decode().splitlines(keepends=True)
        assert lines[0].endswith(",model\n") and all(x.endswith(",vdr-tca\n") for x in lines[1:])
        text = "".join(x.rsplit(",", 1)[0] + "\n" for x in lines).encode()
    assert text == (GOLDEN / out.name).read_bytes()


#: The ensemble kernel's own (0.9.0): a sweep of the VDR-TCA's noisy case on two curves and two
#: replicas, its histograms (the joint counts), and a sweep of a zoo model with a rule of its own
#: (BJH), made when the kernel was first
#: released. Its numbers are its own (its noise words), so they are pinned separately; a change
#: of one byte changes a result.
ENSEMBLE = {
    "sweep-ensemble": "sweep --kernel ensemble --cells 200 --densities 0.05:0.95:10 --family p=0.1,0.9 --replicas 2"
    " --p0 0.5 --seed 12 --transient 100 --steps 400 --no-distributions",
    "hist-ensemble": "histograms --kernel ensemble --cells 200 --densities 0.1:0.7:4 --p0 0.5 --p 0.1 --seed 13"
    " --transient 100 --steps 300",
    "sweep-ensemble-bjh": "sweep --kernel ensemble --model bjh --cells 200 --densities 0.05:0.95:10 --replicas 2"
    " --seed 14 --transient 100 --steps 400 --no-distributions",
}


@pytest.mark.parametrize("name", sorted(ENSEMBLE))
def test_the_ensemble_kernels_outputs_are_those_of_0_9_0(tmp_path, capsys, name):
    out = tmp_path / f"{name}.csv"
    assert main([*ENSEMBLE[name].split(), "--out", str(out)]) == 0, capsys.readouterr().err
    assert out.read_bytes() == (GOLDEN / out.name).read_bytes()
