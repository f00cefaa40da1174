"""The file loaders (presets, saved sweeps) refuse every malformed file with engine.files.strict.FileFormatError.

Each test here is a defect of issue 11 (items 1 and 2): before the fix the file was accepted and failed
later, or an exception other than the project's own escaped the loader (EOFError, AttributeError,
OverflowError, RecursionError), or a zip bomb grew the memory by 1 GB before the refusal.
"""

import io
import json
import struct
import tracemalloc
import zipfile
import zlib
from pathlib import Path

import numpy as np
import pytest

from engine.files import presets, strict, tables
from engine.files import saved as saved_files
from engine.measure.measurement import Measurement
from engine.models import ModelParameters
from engine.sweep.runner import run_sweep
from engine.sweep.spec import Curve, SweepSpec


@pytest.fixture(scope="module")
def saved():
    """A small finished sweep: (result, npz bytes)."""
    base = ModelParameters.create(100, vehicles=0, p0=0.5, p=0.2, seed=3)
    spec = SweepSpec(
        base,
        (10, 30, 50),
        Measurement(5, 40),
        curves=(Curve("p=0.2", (("p", 0.2),)), Curve("vmax=3", (("vmax", 3),))),
        replicas=2,
    )
    result = run_sweep(spec, threads=1)
    return result, saved_files.save_sweep_bytes(result, {"kind": "fundamental", "name": "small"})


def _members(data: bytes) -> dict:
    with np.load(io.BytesIO(data), allow_pickle=False) as z:
        return {name: z[name] for name in z.files}


def _pack(members: dict) -> bytes:
    buf = io.BytesIO()
    np.savez_compressed(buf, **members)
    return buf.getvalue()


def _with_meta(data: bytes, change) -> bytes:
    members = _members(data)
    meta = json.loads(str(members["meta"]))
    change(meta)
    members["meta"] = np.array(json.dumps(meta))
    return _pack(members)


def _with_meta_text(data: bytes, text: str) -> bytes:
    members = _members(data)
    members["meta"] = np.array(text)
    return _pack(members)


def _refused(tmp_path, data: bytes, match: str | None = None):
    path = tmp_path / "bad.npz"
    path.write_bytes(data)
    with pytest.raises(strict.FileFormatError, match=match) as info:
        saved_files.load_sweep(path)
    message = str(info.value)
    assert "\n" not in message and message.startswith(f"{path}: not a saved VDR-TCA sweep")
    return message


def test_file_format_error_is_a_value_error():
    assert issubclass(strict.FileFormatError, ValueError)


def test_valid_sweep_round_trips(tmp_path, saved):
    result, data = saved
    path = tmp_path / "ok.npz"
    path.write_bytes(data)
    back, meta = saved_files.load_sweep(path, with_meta=True)
    assert back.spec == result.spec and meta["kind"] == "fundamental" and meta["name"] == "small"
    assert tables.sweep_csv(back) == tables.sweep_csv(result)
    assert tables.histogram_csv(back) == tables.histogram_csv(result)
    for name in ("seeds", "speed_counts", "completed"):
        assert np.array_equal(getattr(back, name), getattr(result, name))
        assert getattr(back, name).flags.writeable


# -- item 1: exceptions that escaped ------------------------------------------------------------
def test_empty_npz_is_refused_not_eoferror(tmp_path):
    _refused(tmp_path, b"")


def test_missing_or_unreadable_file_is_refused(tmp_path):
    with pytest.raises(strict.FileFormatError):
        saved_files.load_sweep(tmp_path / "nope.npz")
    with pytest.raises(strict.FileFormatError, match="not a regular file|folder"):
        saved_files.load_sweep(tmp_path)


@pytest.mark.parametrize("base", [[1, 2], "K=300", 7, None])
def test_meta_base_of_the_wrong_type_is_refused_not_attributeerror(tmp_path, saved, base):
    _refused(tmp_path, _with_meta(saved[1], lambda m: m.update(base=base)), "base")


def test_infinite_vehicles_are_refused_not_overflowerror(tmp_path, saved):
    text = json.dumps(json.loads(str(_members(saved[1])["meta"]))).replace(
        '"vehicles": [10, 30, 50]', '"vehicles": [1e999, 30, 50]'
    )
    assert "1e999" in text
    _refused(tmp_path, _with_meta_text(saved[1], text), "vehicles|finite")


def test_deeply_nested_meta_is_refused_not_recursionerror(tmp_path, saved):
    _refused(tmp_path, _with_meta_text(saved[1], "[" * 100_000 + "]" * 100_000), "deep|nested")


def test_a_400_digit_elapsed_is_refused_not_overflowerror(tmp_path, saved):
    text = str(_members(saved[1])["meta"])
    meta = json.loads(text)
    text = text.replace(f'"elapsed": {json.dumps(meta["elapsed"])}', '"elapsed": ' + "9" * 400)
    assert "9" * 400 in text
    _refused(tmp_path, _with_meta_text(saved[1], text), "elapsed|digits")


# -- item 2: everything checked against the spec ------------------------------------------------
@pytest.mark.parametrize(
    "member, bad",
    [
        ("scalar_flow", lambda a: a[:, :2]),
        ("scalar_flow", lambda a: a.astype(np.float32)),
        ("seeds", lambda a: a[..., :1]),
        ("seeds", lambda a: a.astype(np.int64)),
        ("speed_counts", lambda a: a[:, :, :-1]),
        ("speed_counts", lambda a: a.astype(np.float64)),
        ("space_gap_counts", lambda a: a.astype(np.float64) + 0.5),
        ("time_gap_counts", lambda a: a[None]),
        ("completed", lambda a: a.astype(np.uint8)),
        ("completed", lambda a: a[..., 0]),
        ("speed_counts", lambda a: a - a.max() - 1),  # negative counts
    ],
)
def test_arrays_of_the_wrong_dtype_or_shape_are_refused(tmp_path, saved, member, bad):
    members = _members(saved[1])
    members[member] = bad(members[member])
    _refused(tmp_path, _pack(members), member)


def test_missing_and_foreign_members_are_refused(tmp_path, saved):
    members = _members(saved[1])
    del members["scalar_m2"]
    _refused(tmp_path, _pack(members), "scalar_m2")
    members = _members(saved[1])
    members["extra"] = np.zeros(3)
    _refused(tmp_path, _pack(members), "extra")


def test_a_statistic_added_after_a_file_was_written_loads_as_nan(tmp_path, saved, monkeypatch):
    """A saved sweep has an array per statistic of its version: one that a later version added
    (observables.STATISTICS' ``since``) is absent from older files and loads as NaN, the others
    as written; a file of a version that had the statistic must still have its array."""
    from engine.measure import observables

    result, data = saved
    members = _members(data)
    del members["scalar_stopped_fraction"]
    path = tmp_path / "older.npz"
    path.write_bytes(_pack(members))
    _refused(tmp_path, _pack(members), "no scalar_stopped_fraction array")  # its version had it
    newer = tuple(
        observables.Statistic(s.name, s.unit, s.words, s.real, since="999.0.0") if s.name == "stopped_fraction" else s
        for s in observables.STATISTICS
    )
    monkeypatch.setattr(observables, "STATISTICS", newer)
    back = saved_files.load_sweep(path)
    assert np.isnan(back.scalars["stopped_fraction"]).all()
    for name in observables.SCALARS:
        if name != "stopped_fraction":
            np.testing.assert_array_equal(back.scalars[name], result.scalars[name])


FIXTURES = Path(__file__).resolve().parents[2] / "fixtures" / "0.7.1"


def test_files_of_0_7_1_open_and_read_the_same_numbers():
    """Saved sweeps, a saved phase diagram and presets written by 0.7.1 (tests/fixtures/0.7.1,
    before the engine moved into rooms) open, and give the tables 0.7.1 wrote from them, byte for
    byte."""
    from engine.files.phase import load_phase, phase_csv

    for name in ("sweep", "sweep-stca-road"):
        result = saved_files.load_sweep(FIXTURES / f"{name}.npz")
        assert tables.sweep_csv(result) == (FIXTURES / f"{name}.csv").read_text()
    assert tables.histogram_csv(saved_files.load_sweep(FIXTURES / "sweep.npz")) == (FIXTURES / "sweep.hist.csv").read_text()
    spec, maps = load_phase(FIXTURES / "phase.npz")
    assert phase_csv(spec, maps) == (FIXTURES / "phase.csv").read_text()
    live = presets.read_preset_file(FIXTURES / "preset-live.json")
    assert live["params"].model == "bjh" and live["params"].cells == 100 and live["name"] == "bjh live"
    sweep = presets.read_preset_file(FIXTURES / "preset-sweep.json")
    assert sweep["spec"] == saved_files.load_sweep(FIXTURES / "sweep.npz").spec


def test_a_pickled_member_is_never_loaded(tmp_path, saved):
    members = _members(saved[1])
    members["seeds"] = np.array([{"evil": 1}], dtype=object)
    buf = io.BytesIO()
    np.savez(buf, **members)  # pickles the object array
    _refused(tmp_path, buf.getvalue(), "seeds")


@pytest.mark.parametrize(
    "change, match",
    [
        (lambda m: m.update(name=12), "name"),
        (lambda m: m.update(kind=["fundamental"]), "kind"),
        (lambda m: m.update(unexpected=1), "unexpected"),
        (lambda m: m["curves"][0].update(label=3), "label"),
        (lambda m: m["curves"][0].update(changes=[["cells", 200]]), "cells"),
        (lambda m: m["curves"][0].update(changes=[["seed", 5]]), "seed"),
        (lambda m: m["curves"][0].update(changes=[["vehicles", 5]]), "vehicles"),
        (lambda m: m["curves"][0].update(changes=[["rng", "reference"]]), "rng"),
        (lambda m: m["curves"][0].update(changes=[["ramp", None]]), "ramp"),
        (lambda m: m["curves"][0].update(changes=[["vmax", 2.5]]), "vmax"),
        (lambda m: m["curves"][0].update(changes=[["vmax", "3"]]), "vmax"),
        (lambda m: m.update(vehicles=[10, 1.7, 50]), "vehicles"),
        (lambda m: m.update(vehicles=[10, "12", 50]), "vehicles"),
        (lambda m: m.update(replicas=2.0), "replicas"),
        (lambda m: m["base"].update(cells="100"), "cells"),
        (lambda m: m["base"].update(vmax=True), "vmax"),
        (lambda m: m["base"].update(seed=-1), "seed"),
        (lambda m: m["measurement"].update(steps=40.0), "steps"),
        (lambda m: m["measurement"].update(distributions="yes"), "distributions"),
        (lambda m: m.update(elapsed="1 s"), "elapsed"),
        (lambda m: m.update(elapsed=-1), "elapsed"),
        (lambda m: m.pop("curves"), "curves"),
    ],
)
def test_meta_of_the_wrong_type_or_with_foreign_keys_is_refused(tmp_path, saved, change, match):
    _refused(tmp_path, _with_meta(saved[1], change), match)


def _deflated_zeros_npz(name: str, nbytes: int) -> bytes:
    """A zip bomb: one member ``name.npy`` holding ``nbytes`` zero bytes of float64, deflated (about
    1000:1), built without compressing them (one full-flush block repeated)."""
    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        header, {"descr": "<f8", "fortran_order": False, "shape": (nbytes // 8,)}
    )
    head = header.getvalue()
    block_zeros = b"\0" * (16 << 20)
    assert nbytes % len(block_zeros) == 0
    comp = zlib.compressobj(9, zlib.DEFLATED, -15)
    parts = [comp.compress(head) + comp.flush(zlib.Z_FULL_FLUSH)]
    block = comp.compress(block_zeros) + comp.flush(zlib.Z_FULL_FLUSH)
    parts += [block] * (nbytes // len(block_zeros))
    parts.append(comp.flush())
    data = b"".join(parts)
    crc = zlib.crc32(head)
    for _ in range(nbytes // len(block_zeros)):
        crc = zlib.crc32(block_zeros, crc)
    fname = f"{name}.npy".encode()
    size = len(head) + nbytes
    local = struct.pack("<4sHHHHHIIIHH", b"PK\x03\x04", 20, 0, 8, 0, 0, crc, len(data), size, len(fname), 0)
    central = struct.pack(
        "<4sHHHHHHIIIHHHHHII",
        b"PK\x01\x02",
        20,
        20,
        0,
        8,
        0,
        0,
        crc,
        len(data),
        size,
        len(fname),
        0,
        0,
        0,
        0,
        0,
        0,
    )
    body = local + fname + data
    cd = central + fname
    end = struct.pack("<4sHHHHIIH", b"PK\x05\x06", 0, 0, 1, 1, len(cd), len(body), 0)
    return body + cd + end


def test_zip_bomb_is_refused_before_it_is_decompressed(tmp_path, saved):
    bomb = _deflated_zeros_npz("scalar_flow", 1 << 30)
    assert len(bomb) < 2 << 20
    with zipfile.ZipFile(io.BytesIO(bomb)) as zf:  # a valid zip: what the header says is true
        assert zf.getinfo("scalar_flow.npy").file_size > 1 << 30
    # Put it among the members of a valid saved sweep (copied raw: recompressing would inflate it).
    members = _members(saved[1])
    del members["scalar_flow"]
    rest = _pack(members)
    path = tmp_path / "bomb.npz"
    path.write_bytes(_append_raw_member(rest, bomb))
    with zipfile.ZipFile(path) as zf:
        assert zf.getinfo("scalar_flow.npy").file_size > 1 << 30
    tracemalloc.start()
    try:
        with pytest.raises(strict.FileFormatError, match="scalar_flow"):
            saved_files.load_sweep(path)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 64 << 20, f"peak {peak >> 20} MiB while refusing a zip bomb"


def _append_raw_member(zip_bytes: bytes, single_member_zip: bytes) -> bytes:
    """``zip_bytes`` plus the one member of ``single_member_zip``, copied raw (not recompressed)."""
    src = zipfile.ZipFile(io.BytesIO(single_member_zip))
    (info,) = src.infolist()
    lhs = single_member_zip[: 30 + len(info.filename)]
    raw = single_member_zip[30 + len(info.filename) : 30 + len(info.filename) + info.compress_size]
    dst = zipfile.ZipFile(io.BytesIO(zip_bytes))
    infos = dst.infolist()
    cd_offset = dst.start_dir
    body = zip_bytes[:cd_offset] + lhs + raw
    central = []
    for i in infos:
        central.append(_central_record(zip_bytes, i))
    fname = info.filename.encode()
    central.append(
        struct.pack(
            "<4sHHHHHHIIIHHHHHII",
            b"PK\x01\x02",
            20,
            20,
            0,
            8,
            0,
            0,
            info.CRC,
            info.compress_size,
            info.file_size,
            len(fname),
            0,
            0,
            0,
            0,
            0,
            cd_offset,
        )
        + fname
    )
    cd = b"".join(central)
    n = len(infos) + 1
    end = struct.pack("<4sHHHHIIH", b"PK\x05\x06", 0, 0, n, n, len(cd), len(body), 0)
    return body + cd + end


def _central_record(zip_bytes: bytes, info: zipfile.ZipInfo) -> bytes:
    """The central-directory record of ``info`` in ``zip_bytes``, as stored."""
    zf = zipfile.ZipFile(io.BytesIO(zip_bytes))
    pos = zf.start_dir
    while True:
        sig, *_ = struct.unpack_from("<4s", zip_bytes, pos)
        assert sig == b"PK\x01\x02"
        n, m, k = struct.unpack_from("<HHH", zip_bytes, pos + 28)
        name = zip_bytes[pos + 46 : pos + 46 + n].decode()
        end = pos + 46 + n + m + k
        if name == info.filename:
            return zip_bytes[pos:end]
        pos = end


# -- presets ------------------------------------------------------------------------------------
def _preset_docs():
    base = ModelParameters.create(300, vehicles=0, p0=0.5, p=0.01)
    spec = SweepSpec(base, (10, 20), Measurement(10, 50), curves=(Curve("p=0.1", (("p", 0.1),)),))
    live = ModelParameters.create(300, vehicles=50, seed=7)
    return (
        json.loads(presets.preset_text("fundamental", spec=spec, name="fd")),
        json.loads(presets.preset_text("live", params=live, transient=5, name="live")),
    )


def test_valid_presets_round_trip():
    sweep_doc, live_doc = _preset_docs()
    back = presets.read_preset(json.dumps(sweep_doc))
    assert back["kind"] == "fundamental" and back["name"] == "fd" and len(back["spec"].vehicles) == 2
    back = presets.read_preset(json.dumps(live_doc))
    assert back["kind"] == "live" and back["params"].vehicles == 50 and back["transient"] == 5


@pytest.mark.parametrize(
    "text, match",
    [
        ("", "JSON"),
        ("[" * 100_000 + "]" * 100_000, "deep|nested"),
        (
            '{"format": "vdr-tca-preset", "kind": "live", "parameters": {"cells": ' + "9" * 400 + "}}",
            "digits|cells",
        ),
        ("\ud800", "JSON|UTF|surrogate"),
        ("[]", "preset"),
        ("null", "preset"),
    ],
)
def test_preset_text_that_is_not_a_preset_is_refused(text, match):
    with pytest.raises(strict.FileFormatError, match=match):
        presets.read_preset(text)


@pytest.mark.parametrize(
    "which, change, match",
    [
        (0, lambda d: d["sweep"].update(vehicles=["1e999"]), "vehicles"),
        (0, lambda d: d["sweep"].update(base=[1]), "base"),
        (0, lambda d: d["sweep"].update(base="K=300"), "base"),
        (0, lambda d: d["sweep"].update(vehicles=[1.7]), "vehicles"),
        (0, lambda d: d["sweep"].update(vehicles=["12"]), "vehicles"),
        (0, lambda d: d["sweep"]["curves"][0].update(changes=[["cells", 100]]), "cells"),
        (0, lambda d: d["sweep"]["curves"][0].update(changes=[["p", "0.1"]]), "p"),
        (0, lambda d: d["sweep"]["curves"][0].update(label=None), "label"),
        (0, lambda d: d["sweep"]["curves"][0].update(changes=[["p", 0.1, 3]]), "changes"),
        (0, lambda d: d.update(name=5), "name"),
        (0, lambda d: d.update(version=2), "version"),
        (0, lambda d: d.update(extra=True), "extra"),
        (0, lambda d: d["sweep"].update(replicas=10**6), "runs|replicas"),
        (1, lambda d: d["parameters"].update(vehicles=1.7), "vehicles"),
        (1, lambda d: d["parameters"].update(vehicles="12"), "vehicles"),
        (1, lambda d: d["parameters"].update(ramp=[0, 1]), "ramp"),
        (1, lambda d: d["parameters"].update(ramp={"p_start": 0, "p_end": 1}), "duration"),
        (1, lambda d: d["parameters"].update(p_by_speed="0,1,1,1,1,1"), "p_by_speed"),
        (1, lambda d: d["parameters"].update(density=0.9), "density"),
        (1, lambda d: d.update(transient=True), "transient"),
        (1, lambda d: d.update(parameters=None), "parameters"),
    ],
)
def test_preset_fields_of_the_wrong_type_are_refused(which, change, match):
    doc = _preset_docs()[which]
    change(doc)
    with pytest.raises(strict.FileFormatError, match=match):
        presets.read_preset(json.dumps(doc))


def test_preset_with_infinite_vehicles_is_refused_not_overflowerror():
    doc = _preset_docs()[0]
    text = json.dumps(doc).replace('"vehicles": [10, 20]', '"vehicles": [1e999, 20]')
    assert "1e999" in text
    with pytest.raises(strict.FileFormatError):
        presets.read_preset(text)


def test_read_preset_file(tmp_path):
    path = tmp_path / "p.json"
    path.write_text(json.dumps(_preset_docs()[1]))
    assert presets.read_preset_file(path)["kind"] == "live"
    path.write_bytes(b"\xff\xfe\x00")
    with pytest.raises(strict.FileFormatError, match="UTF-8"):
        presets.read_preset_file(path)
    with pytest.raises(strict.FileFormatError):
        presets.read_preset_file(tmp_path / "missing.json")
    with pytest.raises(strict.FileFormatError):
        presets.read_preset_file(tmp_path)
