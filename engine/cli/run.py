"""``vdr-tca run``: one run; its per-step series CSV, and on request its time-space diagram, its
local measurements (beside NAME.csv: NAME.detectors.csv, NAME.tiles.csv, NAME.vehicles.csv) and a
video, with one sidecar."""

from __future__ import annotations

import argparse
import sys
from typing import NamedTuple

from engine.cli.options import (
    COUNTS,
    OPTION_OF,
    PATH_DEFAULT,
    Once,
    Progress,
    RunFailure,
    UsageError,
    add_field,
    add_model_options,
    check_outputs,
    measurement_of,
    model_fields,
    parameters_of,
    stop_if_interrupted,
)
from engine.models import NoiseRamp
from engine.schema import COMMAND, DETECTORS, ROAD, VIDEO, ParameterError, check_int, shown

#: The memory one ``run`` may keep: its per-step series and its time-space diagram (``--history``).
RUN_MEMORY_BUDGET = 1 << 30
#: Bytes ``run`` keeps per measured step: the kernel's int64 counts (4 columns) and their
#: concatenation, the float64 series table (5 columns) and the step number.
SERIES_BYTES_PER_STEP = 8 * (4 + 4 + 5 + 1)


def add_arguments(r: argparse.ArgumentParser) -> None:
    add_model_options(r)
    where = r.add_mutually_exclusive_group()  # one of them on a ring (_parameters); an open road starts empty
    fields = model_fields()
    for name in COUNTS:
        add_field(where, fields[name])
    add_field(r, COMMAND["p_ramp"])
    r.add_argument("--out", required=True, action=Once, help="output CSV (step, flow, speed, m1, m2, stopped_fraction)")
    r.add_argument("--history", metavar="TX.npz", action=Once, help="also save the time-space diagram")
    add_field(r, COMMAND["history_rows"])
    d = r.add_argument_group(
        "local measurements (beside --out NAME.csv: NAME.detectors.csv, NAME.tiles.csv, NAME.vehicles.csv)"
    )
    for f in DETECTORS:
        add_field(d, f)
    b = r.add_argument_group(
        "the road: a ring or an open road (every model), bottlenecks (the light and the slow zone: models of the "
        "Nagel-Schreckenberg family, vdr-tca models), an on-ramp (open roads)"
    )
    for f in ROAD:
        add_field(b, f)
    v = r.add_argument_group("video")
    for f in VIDEO:
        add_field(v, f, **PATH_DEFAULT.get(f.name, {}))


class RunPlan(NamedTuple):
    """What a run's options ask for, checked (:func:`run_plan`): its parameters (the ramp
    included) and measurement, the rows of time-space diagram to keep (0: none), the local
    measurements (a DetectorSpec or None) and the road (None: a plain ring)."""

    params: object
    measurement: object
    history_rows: int
    detectors: object
    road: object


def run_plan(args) -> RunPlan:
    """The run the parsed options ask for (``vdr-tca run``, and engine.lab.run through the same
    options), every check but the outputs' done: ParameterError or UsageError naming the option."""
    measurement = measurement_of(args)
    params = _parameters(args, measurement)
    history_rows = _history_rows(args, measurement.steps)
    rows_option = "--history-rows" if args.history_rows is not None else "--history"
    _check_run_memory(measurement.steps, history_rows, params.cells, rows_option)
    spec = _detector_spec(args, params)
    if spec is not None:
        _check_local_memory(spec, params, measurement.steps, history_rows)
    from engine.models import road_from_texts, road_options

    road = road_from_texts(args.light, args.slow_zone, params, **road_options(args))
    return RunPlan(params, measurement, history_rows, spec, road)


def measure(plan: RunPlan, **callbacks):
    """Run ``plan`` (engine.runs.run, its series kept): the RunResult. ``callbacks``: ``should_stop``,
    ``on_chunk`` (engine.runs.run's)."""
    from engine import runs

    return runs.run(
        plan.params, plan.measurement, keep_series=True, history_rows=plan.history_rows, detectors=plan.detectors,
        road=plan.road, **callbacks,
    )  # fmt: skip


def run(args, argv) -> None:
    from engine.files.bundles import local_files
    from engine.measure.detectors import LOCAL_TABLES

    plan = run_plan(args)
    params, measurement, history_rows, spec, road = plan
    local = local_files(args.out, spec)
    check_outputs(
        [("--out", args.out, True), ("--history", args.history, False), ("--video", args.video, False)]
        + [(LOCAL_TABLES[name].option, path, False) for name, path in local.items()]
    )
    video = _video_options(args)
    if video is not None:
        from engine.files.video import check_video_budget

        try:  # from the options, before the run (a GIF over its budget, refused after it, lost it)
            check_video_budget(args.video, params.cells, measurement.steps, kind=video["kind"], every=video["every"])
        except ValueError as exc:
            raise UsageError(f"--video: {exc}") from None
    result = measure(plan)
    stop_if_interrupted()
    video_failure = None
    if video is not None:
        try:
            recording = _record_video(args, params, measurement, road, spec)
        except OSError as exc:  # a full disk: the run's own outputs are still written, without it
            video_failure, video = exc, None
        else:
            if recording.fps != video["fps"]:  # a GIF's 100/n frames/s
                video = {**video, "fps": recording.fps, "fps_asked": video["fps"]}
    video = None if video is None else {"file": str(args.video), **video}
    write_files(args.out, argv, result, spec, road, history=args.history, video=video)
    if video_failure is not None:
        raise RunFailure(
            f"--video: {args.video}: {video_failure.strerror}; no video written, the run's outputs "
            f"were: {args.out} and its sidecar (which names no video)"
        )


def _parameters(args, measurement):
    """The model's parameters the options ask for (the count of vehicles, ``--p-ramp``), checked
    against the measurement."""
    where = {"density": args.density} if args.density is not None else {"vehicles": args.vehicles}
    if args.density is None and args.vehicles is None:
        if ROAD["road"].check(args.road) != "open":
            raise UsageError("--density: required (or --vehicles)")
        where = {"vehicles": 0}  # an open road starts empty unless told otherwise
    params = parameters_of(args, **where)
    if args.p_ramp is not None:
        start, sep, end = args.p_ramp.partition(":")
        try:
            if not sep:
                raise ValueError
            ramp = NoiseRamp(
                float(start), float(end), duration=measurement.steps, start_step=measurement.transient
            )
        except ValueError as exc:
            if isinstance(exc, ParameterError):
                raise
            raise ParameterError(
                "ramp", f"expected P_START:P_END with numbers in [0, 1], got {shown(args.p_ramp)}"
            ) from None
        params = params.with_changes(ramp=ramp)
    measurement.check(params)
    return params


def _history_rows(args, steps: int) -> int:
    """The rows of time-space diagram kept (``--history``, ``--history-rows``; 0: none)."""
    if args.history is None:
        return 0
    hr = args.history_rows
    if hr is None:
        return steps
    if not isinstance(hr, int) or not 1 <= hr <= steps:
        raise ParameterError("history_rows", f"must be an integer in [1, {steps}], got {shown(hr)}")
    return hr


def _check_run_memory(steps: int, rows: int, cells: int, rows_option: str) -> None:
    series = steps * SERIES_BYTES_PER_STEP
    diagram = rows * cells
    if series + diagram <= RUN_MEMORY_BUDGET:
        return
    mib = RUN_MEMORY_BUDGET >> 20
    if series > RUN_MEMORY_BUDGET or not rows:
        raise UsageError(
            f"--steps: run keeps the series of every measured step ({SERIES_BYTES_PER_STEP} bytes each), "
            f"at most {RUN_MEMORY_BUDGET // SERIES_BYTES_PER_STEP} steps in its {mib} MiB memory budget; "
            f"got {steps} (a sweep keeps no series)"
        )
    raise UsageError(
        f"{rows_option}: {rows} rows x {cells} cells of diagram and the series of {steps} steps are over "
        f"the {mib} MiB memory budget of a run; at most {(RUN_MEMORY_BUDGET - series) // cells} rows "
        "(--history-rows)"
    )


def _check_local_memory(spec, params, steps: int, rows: int) -> None:
    """The local measurements in what the run's memory budget leaves (its series, its diagram),
    from the options, before the run (ParameterError naming the option that asks for most)."""
    from engine.measure.detectors import check_local_memory, expected_records

    left = RUN_MEMORY_BUDGET - steps * SERIES_BYTES_PER_STEP - rows * params.cells
    tiles = spec.tiles[1] if spec.tiles else 1
    check_local_memory(
        spec, params.cells, left, windows=-(-steps // spec.window), tile_rows=-(-steps // tiles),
        records=expected_records(len(spec.positions), steps, params.vehicles / params.cells, params.vmax, params.length),
    )  # fmt: skip


def _detector_spec(args, params):
    """The local measurements the options ask for (None: none); ParameterError names the option."""
    from engine.measure.detectors import DetectorSpec, parse_positions, parse_tiles

    window = check_int("detector_window", args.detector_window, 1, DETECTORS["detector_window"].hi)
    positions = parse_positions(args.detectors, params.cells) if args.detectors else ()
    tiles = parse_tiles(args.tiles) if args.tiles else None
    if not positions:
        for name, given in (("detector_window", window != DETECTORS["detector_window"].default),
                            ("vehicle_records", args.vehicle_records)):  # fmt: skip
            if given:
                raise UsageError(f"{OPTION_OF[name]}: needs --detector (where to measure)")
    if tiles is None and args.edie != DETECTORS["edie"].default:
        raise UsageError("--edie: needs --tiles (what to integrate over)")
    if not positions and tiles is None:
        return None
    spec = DetectorSpec(positions, window, tiles, args.vehicle_records, args.edie)
    spec.check(params.cells)
    return spec


def _video_options(args) -> dict | None:
    from engine.files.video import check_video_path

    fps = check_int("video_fps", args.video_fps, 1, VIDEO["video_fps"].hi)
    every = check_int("video_every", args.video_every, 1, VIDEO["video_every"].hi)
    if args.video_kind not in VIDEO["video_kind"].choices:
        raise ParameterError("video_kind", f"must be timespace or ring, got {shown(args.video_kind)}")
    given = [f.option for f in VIDEO if f.name != "video" and getattr(args, f.name) != f.default]
    if args.video is None:
        if given:
            raise UsageError(f"{given[0]}: needs --video (the file to record)")
        return None
    try:
        check_video_path(args.video)
    except ValueError as exc:
        raise UsageError(f"--video: {exc}") from None
    return {"kind": args.video_kind, "fps": fps, "every": every}


def _record_video(args, params, measurement, road, spec):
    """The measured steps again (the same seed: the same run) as a video; its Recording. A GIF
    that cannot play at --video-fps says at what rate it plays."""
    from engine.files.video import fps_note, record_run, video_suffix
    from engine.simulation import Simulation

    if video_suffix(args.video) == ".gif" and fps_note(args.video_fps):
        sys.stderr.write(f"vdr-tca: note: --video-fps: {fps_note(args.video_fps)}\n")

    sim = Simulation(params, road=road)
    left = measurement.transient
    while left:
        n = min(left, 1 << 16)
        sim.advance(n, series=False)
        left -= n
    progress = Progress("video")
    try:
        return record_run(
            sim, measurement.steps, args.video, kind=args.video_kind, fps=args.video_fps,
            every=args.video_every, detectors=spec.positions if spec is not None else (),
            progress=progress,
        )  # fmt: skip
    finally:
        progress.close()


def write_files(out, argv, result, spec, road, *, history=None, video=None) -> None:
    """The run's files (engine.files.bundles.write_run) at ``out``: the series, the diagram (at
    ``history``, a path; None: none), the local measurements (``spec``), the sidecar with the road
    and the video (``video``: its file and options, recorded elsewhere)."""
    from engine.files.atomic import AtomicOutputs
    from engine.files.bundles import LocalReadings, write_run
    from engine.files.tables import run_sidecar
    from engine.measure.detectors import LOCAL_TABLES

    diagram = local = None
    if history:
        diagram = (history, result.history, result.params, result.measurement.transient + 1)
    if spec is not None:
        readings = {t.name: getattr(result.detectors, t.reading)() for t in LOCAL_TABLES.values() if t.measured(spec)}
        local = LocalReadings(spec, result.params, readings)
    extra = {}
    if road is not None:
        extra["road"] = road.to_dict()
    if video is not None:
        extra["video"] = video
    with AtomicOutputs() as files:
        write_run(files, out, result.steps, result.series, run_sidecar(result, argv), history=diagram,
                  local=local, extra=extra,
                  profile=None if result.summary.road is None else result.summary.road.profile)  # fmt: skip
