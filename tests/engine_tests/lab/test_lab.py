"""The notebook API (engine.lab, issue 25): the same numbers as ``vdr-tca`` for the same options and
seed (its CSVs compared as text, every column), tables with the CSV's columns, labelled Datasets
(dims, coordinates, provenance), NetCDF and Zarr round trips without loss, refusals named by the
keyword, progress only when interactive, the optional extra's message, and plot() through the entry
point. Tiny rings and few steps: the whole file runs in seconds once the kernels are compiled."""

import json
import os
import sys
import types

import numpy as np
import pytest

pd = pytest.importorskip("pandas")
xr = pytest.importorskip("xarray")

from engine import __version__, lab  # noqa: E402
from engine.cli import main  # noqa: E402
from engine.files.strict import json_line  # noqa: E402
from engine.files.tables import histogram_csv, sweep_csv  # noqa: E402
from engine.schema import ParameterError  # noqa: E402

TINY = {"transient": 3, "steps": 20, "threads": 1, "progress": False}
TINY_ARGV = ["--transient", "3", "--steps", "20", "--threads", "1"]


def _cli(argv, tmp_path, name="cli.csv"):
    out = tmp_path / name
    assert main([*map(str, argv), "--out", str(out)]) == 0
    return out


def _frame(path):
    from engine.lab.labels import exact_floats

    return pd.read_csv(path, **exact_floats(pd))


#: (lab keywords, the same as vdr-tca options): a family by a list, a family by families=, a model
#: of the zoo with its own parameter, several replicas, an open road's rate sweep, a bottleneck.
SWEEPS = [
    (dict(model=None, cells=50, densities="0.1:0.5:3", p=[0.1, 0.5], replicas=2, seed=7),
     ["--cells", 50, "--densities", "0.1:0.5:3", "--family", "p=0.1,0.5", "--replicas", 2, "--seed", 7]),
    (dict(model="stca", cells=40, densities=[0.2, 0.35], families={"vmax": [2, 4]}, p=0.3, seed=2**64 - 1),
     ["--model", "stca", "--cells", 40, "--densities", "0.2,0.35", "--family", "vmax=2,4", "--p", 0.3,
      "--seed", 2**64 - 1]),
    (dict(model="kkw", cells=300, densities=np.array([0.02, 0.05]), replicas=3),
     ["--model", "kkw", "--cells", 300, "--densities", "0.02,0.05", "--replicas", 3]),
    (dict(model="tasep", road="open", cells=30, alphas="0.2:0.8:3", beta=0.6, seed=5),
     ["--model", "tasep", "--road", "open", "--cells", 30, "--alphas", "0.2:0.8:3", "--beta", 0.6, "--seed", 5]),
    (dict(model="stca", cells=50, densities="0.2,0.4", light="20:5:5", seed=3),
     ["--model", "stca", "--cells", 50, "--densities", "0.2,0.4", "--light", "20:5:5", "--seed", 3]),
    (dict(model=None, cells=64, densities="0.1:0.5:3", replicas=4, kernel="ensemble", distributions=False, seed=3),
     ["--cells", 64, "--densities", "0.1:0.5:3", "--replicas", 4, "--kernel", "ensemble", "--no-distributions",
      "--seed", 3]),
]  # fmt: skip


@pytest.mark.parametrize("keywords, argv", SWEEPS)
def test_a_sweep_gives_the_numbers_of_vdr_tca_sweep(tmp_path, keywords, argv):
    model = keywords.pop("model")
    fd = lab.sweep(model, **keywords, **TINY)
    out = _cli(["sweep", *argv, *TINY_ARGV], tmp_path)
    assert sweep_csv(fd.result) == out.read_text()  # every column, every digit
    table = fd.to_pandas()
    pd.testing.assert_frame_equal(table, _frame(out))
    assert list(table.columns) == out.read_text().splitlines()[0].split(",")
    doc = json.loads(out.with_suffix(".json").read_text())
    for key in ("parameters", "measurement", "vehicles", "curves", "seeds", "root_seed", "replicas", "derived"):
        assert fd.sidecar[key] == doc[key], key
    assert fd.command[:2] == ["vdr-tca", "sweep"]


def test_the_command_line_a_sweep_records_gives_its_numbers(tmp_path):
    fd = lab.sweep("stca", cells=40, densities="0.2,0.4", p=[0.2, 0.6], seed=11, **TINY)
    assert main([*fd.command[1:], "--out", str(tmp_path / "again.csv")]) == 0
    assert (tmp_path / "again.csv").read_text() == sweep_csv(fd.result)


def test_histograms_give_the_distributions_of_vdr_tca_histograms(tmp_path):
    h = lab.histograms("stca", cells=40, densities="0.2,0.5", seed=4, **TINY)
    out = _cli(["histograms", "--model", "stca", "--cells", 40, "--densities", "0.2,0.5", "--seed", 4, *TINY_ARGV],
               tmp_path)  # fmt: skip
    assert histogram_csv(h.result) == out.read_text()
    pd.testing.assert_frame_equal(h.to_pandas(), _frame(out))
    assert h.to_pandas("points").shape[0] == 2
    with pytest.raises(ParameterError, match="^distributions: "):
        lab.histograms(cells=40, densities="0.2", distributions=False, **TINY)


def test_a_run_gives_the_series_and_diagram_of_vdr_tca_run(tmp_path):
    r = lab.run("bjh", density=0.3, cells=40, seed=9, history=True, detectors="10,30", **TINY_PROGRESS)
    out = _cli(["run", "--model", "bjh", "--density", 0.3, "--cells", 40, "--seed", 9, "--transient", 3,
                "--steps", 20, "--history", tmp_path / "tx.npz", "--detector", "10,30"], tmp_path)  # fmt: skip
    pd.testing.assert_frame_equal(r.to_pandas(), _frame(out))
    with np.load(tmp_path / "tx.npz") as f:
        np.testing.assert_array_equal(r.result.history, f["diagram"])
    detectors = out.with_name("cli.detectors.csv")
    pd.testing.assert_frame_equal(r.to_pandas("detectors"), _frame(detectors))
    doc = json.loads(out.with_suffix(".json").read_text())
    assert r.sidecar["summary"] == pytest.approx(doc["summary"], nan_ok=True)
    assert r.sidecar["parameters"] == doc["parameters"] and r.sidecar["detectors"] == doc["detectors"]
    r.save(tmp_path / "r.csv")
    assert (tmp_path / "r.csv").read_text() == out.read_text()
    assert (tmp_path / "r.detectors.csv").read_text() == detectors.read_text()


TINY_PROGRESS = {"transient": 3, "steps": 20, "progress": False}


def test_a_phase_diagram_gives_the_tables_of_vdr_tca_phase(tmp_path):
    ph = lab.phase("stca", x=("p", 0.1, 0.5, 2), y="vmax=2,3", cells=30, densities="0.2,0.4,0.6", seed=1, **TINY)
    out = _cli(["phase", "--model", "stca", "--x", "p=0.1:0.5:2", "--y", "vmax=2,3", "--cells", 30,
                "--densities", "0.2,0.4,0.6", "--seed", 1, *TINY_ARGV], tmp_path)  # fmt: skip
    pd.testing.assert_frame_equal(ph.to_pandas(), _frame(out))
    pd.testing.assert_frame_equal(ph.to_pandas("points"), _frame(out.with_name("cli.points.csv")))
    ds = ph.to_xarray()
    assert dict(ds["capacity"].sizes) == {"y": 2, "x": 2}
    assert ds.x.attrs["long_name"] == "p" and list(ds.x.values) == [0.1, 0.5]
    np.testing.assert_array_equal(ds["capacity"].values, ph.result.maps["capacity"].T)
    assert set(ph.to_pandas()["quantity"]) == set(ph.spec.quantity_names)
    ph.save(tmp_path / "ph.csv")  # the command line's own writer: the same files
    assert (tmp_path / "ph.csv").read_text() == out.read_text()
    assert (tmp_path / "ph.points.csv").read_text() == out.with_name("cli.points.csv").read_text()


def test_an_experiment_gives_the_files_of_vdr_tca_experiment(tmp_path):
    e = lab.experiment("fd-normal", scale=0.002, threads=1, progress=False)
    assert main(["experiment", "fd-normal", "--scale", "0.002", "--threads", "1", "--out", str(tmp_path)]) == 0
    assert sweep_csv(e.result.sweep) == (tmp_path / "fd-normal.csv").read_text()
    ds = e.to_xarray()
    assert dict(ds.flow.sizes) == {"curve": 2, "density": 100, "replica": 1}
    assert list(ds.init.values) == ["homogeneous", "jam"]
    assert ds.attrs["figure"] == "fd-normal" and ds.attrs["version"] == __version__
    e.save(tmp_path / "again")
    assert (tmp_path / "again" / "fd-normal.csv").read_text() == (tmp_path / "fd-normal.csv").read_text()


def test_a_time_space_experiment_is_a_labelled_diagram(tmp_path):
    e = lab.experiment("tx-normal", progress=False)
    assert main(["experiment", "tx-normal", "--out", str(tmp_path)]) == 0
    with np.load(tmp_path / "tx-normal-1.npz") as f:
        np.testing.assert_array_equal(e.to_xarray()["timespace"].values[0], f["diagram"])
    pd.testing.assert_frame_equal(e.to_pandas(), _frame(tmp_path / "tx-normal.csv"))
    back = lab.open(e.save(tmp_path / "tx.nc"))
    xr.testing.assert_identical(back.to_xarray(), e.to_xarray())


# -- labelled data --------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def family():
    return lab.sweep(cells=50, densities="0.1:0.5:3", p=[0.1, 0.5], p0=0.5, replicas=2, seed=7, **TINY)


def test_a_sweeps_dataset_is_curve_by_density_by_replica_with_its_provenance(family):
    ds = family.to_xarray()
    assert dict(ds.flow.sizes) == {"curve": 2, "density": 3, "replica": 2}
    assert list(ds.density.values) == pytest.approx([0.1, 0.3, 0.5])
    assert list(ds.p.values) == [0.1, 0.5] and list(ds.model.values) == ["vdr-tca"] * 2
    np.testing.assert_array_equal(ds.flow.mean("replica").values, family.result.mean("flow"))
    np.testing.assert_array_equal(ds.seed.values, family.result.seeds)
    assert ds.seed.dtype == np.uint64
    assert dict(ds.speed_probability.sizes) == {"curve": 2, "density": 3, "speed_class": 6}
    assert list(ds.time_gap_class.values)[-2:] == [">=10", "inf"]
    np.testing.assert_allclose(ds.speed_probability.sum("speed_class"), 1.0)
    attrs = ds.attrs
    assert attrs["version"] == __version__ and attrs["tool"] == "vdr-tca" and attrs["kind"] == "sweep"
    assert json.loads(attrs["parameters"])["p_by_speed"][0] == 0.5  # (nested values as JSON)
    assert json.loads(attrs["seeds"]) == family.result.seeds.tolist()
    assert attrs["root_seed"] == 7 and attrs["kernel"] == "auto"
    assert "parameters" in json.loads(attrs["json_attrs"])
    assert ds.flow.attrs["units"] == "veh/step"


def test_to_pandas_is_the_csv_with_its_columns(family):
    table = family.to_pandas()
    assert list(table.columns) == sweep_csv(family.result).splitlines()[0].split(",")
    assert len(table) == 6 and "flow_sem" in table
    with pytest.raises(ParameterError, match="^table: one of points, distributions"):
        family.to_pandas("nope")


@pytest.mark.parametrize("suffix", [".nc", ".zarr"])
def test_a_sweep_reads_back_without_loss(family, tmp_path, suffix):
    path = family.save(tmp_path / f"fd{suffix}")
    back = lab.open(path)
    assert isinstance(back, lab.Sweep)
    xr.testing.assert_identical(back.to_xarray(), family.to_xarray())
    assert back.to_xarray().attrs == family.to_xarray().attrs
    assert sweep_csv(back.result) == sweep_csv(family.result)
    assert back.spec == family.spec and back.sidecar == json.loads(json_line(family.sidecar))
    family.save(path)  # (replaced)
    xr.testing.assert_identical(lab.open(path).to_xarray(), family.to_xarray())
    assert [p.name for p in tmp_path.iterdir()] == [path.name]  # no part or old store left beside it


@pytest.mark.parametrize("suffix", [".nc", ".zarr"])
def test_a_run_phase_and_open_sweep_read_back_without_loss(tmp_path, suffix):
    results = [
        lab.run("tasep", road="open", cells=30, alpha=0.4, beta=0.7, history=True, **TINY_PROGRESS),
        lab.run(density=0.25, cells=40, seed=3, **TINY_PROGRESS),
        lab.phase("stca", x="p=0.1,0.5", y="vmax=2,3", cells=30, densities="0.2,0.5", **TINY),
        lab.sweep("tasep", road="open", cells=30, betas="0.3,0.9", alpha=0.5, local_tiles="10x10", **TINY),
    ]
    for i, r in enumerate(results):
        back = lab.open(r.save(tmp_path / f"r{i}{suffix}"))
        assert type(back) is type(r)
        xr.testing.assert_identical(back.to_xarray(), r.to_xarray())
        for table in r._tables():
            if table not in ("detectors", "tiles", "vehicles"):
                pd.testing.assert_frame_equal(back.to_pandas(table), r.to_pandas(table))


def test_csv_saves_are_the_command_lines_files(family, tmp_path):
    family.save(tmp_path / "fd.csv")
    assert (tmp_path / "fd.csv").read_text() == sweep_csv(family.result)
    doc = json.loads((tmp_path / "fd.json").read_text())
    assert doc["seeds"] == family.sidecar["seeds"] and doc["command"] == family.command
    with pytest.raises(ParameterError, match="^path: "):
        family.save(tmp_path / "fd.txt")
    with pytest.raises(ParameterError, match="^path: "):
        family.save(tmp_path / "missing" / "fd.csv")


def test_open_refuses_a_dataset_it_did_not_write(tmp_path):
    xr.Dataset({"a": ("x", [1, 2])}).to_netcdf(tmp_path / "other.nc", engine="h5netcdf")
    with pytest.raises(ValueError, match="not a VDR-TCA result"):
        lab.open(tmp_path / "other.nc")
    with pytest.raises(ParameterError, match="^path: "):
        lab.open(tmp_path / "other.csv")


def test_a_dataset_with_a_part_removed_is_refused_in_one_line(family, tmp_path):
    ds = family.to_xarray()
    with pytest.raises(ValueError, match="^not a whole VDR-TCA sweep result: KeyError"):
        lab.from_dataset(ds.drop_vars("flow"))
    with pytest.raises(ParameterError, match="^path: no folder"):
        family.save(tmp_path / "missing" / "fd.nc")


# -- refusals ----------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "call, name, words",
    [
        (lambda: lab.sweep(densities="0.2", p0=2, **TINY), "p0", "[0, 1], got 2"),
        (lambda: lab.sweep(densities="0.2", p0="x", **TINY), "p0", "got 'x'"),
        (lambda: lab.sweep(desnities="0.2", **TINY), "desnities", "did you mean densities"),
        (lambda: lab.sweep("stca", densities="0.2", p0=0.1, **TINY), "p0", "not a parameter of stca"),
        (lambda: lab.sweep(**TINY), "densities", "required (or vehicles)"),
        (lambda: lab.sweep(densities="0.2", vehicles="3", **TINY), "vehicles", "not allowed with densities"),
        (lambda: lab.sweep("nope", densities="0.2", **TINY), "model", "unknown"),
        (lambda: lab.sweep(densities="0.2", p=[0.1, 7], **TINY), "families", "p=7"),
        (lambda: lab.sweep(densities="0.2", alphas="0.1,0.2", **TINY), "alphas", "give road open"),
        (lambda: lab.sweep(densities="0.2", distributions="no", **TINY), "distributions", "True or False"),
        (lambda: lab.sweep(densities="0.2", threads=0, progress=False), "threads", "[1, 1024]"),
        (lambda: lab.sweep(densities="0.2", seed=2**64, **TINY), "seed", "got 18446744073709551616"),
        (lambda: lab.sweep(densities="0.2", steps=float("inf"), transient=3, progress=False), "steps", "inf"),
        (lambda: lab.sweep(densities="0.2", progress="yes", transient=3, steps=20), "progress", "True, False or None"),
        (lambda: lab.run(p0=0.3, **TINY_PROGRESS), "density", "required (or vehicles)"),
        (lambda: lab.run(density=0.2, detector_window=5, **TINY_PROGRESS), "detector_window", "needs detectors"),
        (lambda: lab.run(density=0.2, history="yes", **TINY_PROGRESS), "history", "True or False"),
        (lambda: lab.run(density=0.2, out="x.csv", **TINY_PROGRESS), "out", "not a keyword of lab.run"),
        (lambda: lab.phase(x="p0=0,1", y="p0=0,1", densities="0.2", **TINY), "y", "same parameter"),
        (lambda: lab.phase(x=("p0", 0, 1), y="p=0,1", densities="0.2", **TINY), "x", "expected"),
        (lambda: lab.phase(x="q=0,1", y="p=0,1", densities="0.2", **TINY), "x", "an axis varies"),
        (lambda: lab.experiment("fd-norml"), "name", "did you mean fd-normal"),
        (lambda: lab.experiment("fd-normal", scale=0), "scale", "(0, "),
        (lambda: lab.experiment("fd-normal", kernel="gpu"), "kernel", "one of auto, scalar, ensemble"),
        (lambda: lab.experiment("fd-normal", threads=0), "threads", "[1, 1024]"),
        (lambda: lab.experiment("fd-normal", scheduler="nope"), "scheduler", "expected tcp://HOST:PORT"),
        (lambda: lab.experiment("fd-normal", threads=1, scheduler="tcp://a:1"), "threads", "not with scheduler"),
    ],
)
def test_refusals_name_the_keyword(call, name, words):
    with pytest.raises(ParameterError) as info:
        call()
    assert info.value.name == name, info.value
    assert str(info.value).startswith(f"{name}: ") and words in str(info.value), info.value
    assert "--" not in info.value.reason, info.value


def test_the_keywords_are_the_options_schema_names():
    assert {"densities", "p0", "p", "vmax", "replicas", "seed", "families", "road", "alphas", "kernel", "threads",
            "transient", "steps", "distributions", "light", "local_tiles"} <= set(lab.keywords("sweep"))  # fmt: skip
    assert {"x", "y", "branches", "tolerance"} <= set(lab.keywords("phase"))
    assert "out" not in lab.keywords("run") and "density" in lab.keywords("run")
    with pytest.raises(ParameterError, match="one of run, sweep, histograms, phase, got 'experiment'"):
        lab.keywords("experiment")  # (its keywords are its signature's)


def test_importing_the_notebook_api_loads_no_optional_extra_nor_numba():
    import subprocess

    heavy = "{'pandas', 'xarray', 'tqdm', 'zarr', 'h5netcdf', 'numba'}"
    code = f"import sys; from engine import lab; print(sorted({heavy} & set(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out


def test_an_ensemble_sweeps_dataset_names_each_runs_word_and_lane():
    fd = lab.sweep(cells=64, densities="0.1:0.5:3", replicas=4, kernel="ensemble", distributions=False, **TINY)
    ds = fd.to_xarray()
    assert (ds.lane.values >= 0).all() and (ds.word_seed.values != 0).all()
    assert ds.attrs["kernel"] == "ensemble" and "word_rule" in ds.attrs
    np.testing.assert_array_equal(ds.lane.values, fd.result.lanes)


# -- progress, the extra, plot() ---------------------------------------------------------------------
def test_progress_is_off_unless_interactive(monkeypatch):
    from engine.lab import progress

    monkeypatch.setattr(sys.stderr, "isatty", lambda: False, raising=False)
    monkeypatch.delitem(sys.modules, "IPython", raising=False)
    assert not progress.interactive() and not progress.Bar("x").enabled
    assert progress.Bar("x", True).enabled and not progress.Bar("x", False).enabled
    kernel = types.SimpleNamespace(kernel=object())
    monkeypatch.setitem(sys.modules, "IPython", types.SimpleNamespace(get_ipython=lambda: kernel))
    assert progress.interactive()
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True, raising=False)
    monkeypatch.setitem(sys.modules, "IPython", types.SimpleNamespace(get_ipython=lambda: None))
    assert progress.interactive()


def test_a_forced_bar_counts_the_runs(capsys):
    lab.sweep(cells=30, densities="0.2,0.4", transient=1, steps=5, threads=1, progress=True)
    err = capsys.readouterr().err
    assert "sweep" in err and "100%" in err


def test_tqdm_s_own_switch_turns_even_a_forced_bar_off():
    import subprocess

    # as docs/conf.py sets it for the gallery's kernels (tqdm reads it when it is imported)
    code = ("from engine import lab; lab.sweep(cells=30, densities='0.2,0.4', transient=1, steps=5, threads=1, "
            "progress=True)")  # fmt: skip
    env = {**os.environ, "TQDM_DISABLE": "1"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    assert out.returncode == 0 and out.stderr == "", out


def test_a_missing_extra_says_how_to_install_it(monkeypatch, family):
    monkeypatch.setitem(sys.modules, "xarray", None)
    with pytest.raises(ImportError, match=r"^to_xarray\(\) needs xarray: pip install 'vdr-tca-explorer\[notebook\]'$"):
        family.to_xarray()


def test_a_bar_without_tqdm_says_how_to_install_it(monkeypatch):
    from engine.lab import progress

    monkeypatch.setitem(sys.modules, "tqdm.std", None)
    with pytest.raises(ImportError, match=r"^progress needs tqdm: pip install 'vdr-tca-explorer\[notebook\]'"):
        progress.Bar("x", True)(1, 2)


def test_plot_hands_the_engine_result_to_the_apps_figure_function(monkeypatch, family):
    from engine.lab import results

    calls = []

    class EntryPoint:
        name = "app"

        def load(self):
            return lambda obj, **options: calls.append((obj, options)) or "figure"

    monkeypatch.setattr("importlib.metadata.entry_points", lambda group: [EntryPoint()] if group == results.FIGURES_GROUP else [])
    assert family.plot(width=640) == "figure"
    assert calls == [(family.result, {"width": 640})]
    h = lab.histograms(cells=30, densities="0.2", **TINY)
    h.plot()
    assert calls[-1] == (h.result, {"plots": ("speed", "space_gap", "time_gap")})
    monkeypatch.setattr("importlib.metadata.entry_points", lambda group: [])
    with pytest.raises(RuntimeError, match="plot\\(\\) needs the app's figures"):
        family.plot()


def test_models_lists_the_registry():
    from engine import models

    table = lab.models()
    assert list(table.index) == list(models.MODELS)
    assert "p0=" in table.loc["vdr-tca", "parameters"]


def test_repr_is_short(family):
    text = repr(family)
    assert text.startswith("<lab.Sweep sweep of vdr-tca: 2 curve(s) x 3 point(s) x 2 replica(s)") and "\n" not in text


def test_plot_draws_the_apps_figure_of_each_kind(family, tmp_path):
    notebook = pytest.importorskip("vdrgui.notebook")  # (the app's part of issue 25: its own branch until merged)
    figure = family.plot(width=800, height=400)
    assert (figure.width, figure.height) == (800, 400) and figure.png.startswith(b"\x89PNG")
    assert figure.png == notebook.figure(family.result, width=800, height=400).png
    assert "capacity" in figure.derived_text
    ph = lab.phase("stca", x="p=0.1,0.5", y="vmax=2,3", cells=30, densities="0.2,0.5", **TINY)
    run = lab.run("stca", density=0.3, cells=40, history=True, **TINY_PROGRESS)
    for result in (ph, run, lab.experiment("tx-normal", progress=False)):
        assert result.plot().png.startswith(b"\x89PNG"), result
