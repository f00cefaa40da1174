"""The live simulation: a worker thread that steps the engine, and the buffer the views read.

The worker owns the engine :class:`~engine.simulation.Simulation` and is the only thread that
touches it. The GUI sends it commands through a queue (run, pause, step, step back, reset, noise,
rate, detectors) and reads what it produced from a :class:`LiveBuffer` (and the detectors' readings
from a :class:`~vdrgui.workers.detectors.DetectorReadings`) on a display timer; the lock is held only
to copy arrays. The worker is a :class:`~vdrgui.workers.jobs.Job` (``started``, ``failed``,
``finished`` as every worker has them; the rest is its own, interactive). No widget lives here.
"""

from __future__ import annotations

import queue
import time
import traceback
from dataclasses import dataclass

import numpy as np
from PySide6 import QtCore

from engine import warm_up
from engine.measure.detectors import DetectorSpec
from engine.measure.diagram import coarse_rows
from engine.measure.observables import OPEN_SERIES, SERIES, m2_segments, series_table
from engine.models import ModelParameters
from engine.models.road import Road
from engine.schema import ParameterError
from engine.simulation import Simulation, WordLane, chunk_steps, step_count

from .buffer import LiveBuffer, Pacer, display_factor
from .detectors import DetectorReadings
from .jobs import Job, JobFailed

#: Steps the live view can undo exactly.
REWIND_STEPS = 1000


#: Memory the live display keeps for the diagram's history by default (``vdrgui --history-mb``).
HISTORY_BUDGET_BYTES = 64 << 20

#: The commands the live worker takes from its queue, each a method ``LiveWorker._cmd_<name>``
#: ("stop", which ends its loop, besides); :data:`BEFORE_RESET`: those it carries out before its
#: first reset too (the others need a simulation).
COMMANDS = frozenset({"rate", "detectors", "reset", "run", "pause", "step", "back", "noise", "state"})
BEFORE_RESET = frozenset({"rate", "detectors", "reset"})


def history_rows_for(cells: int, budget_bytes: int = HISTORY_BUDGET_BYTES, wanted: int = 20_000) -> int:
    """Rows of time-space history the display keeps for a lattice of ``cells`` cells."""
    width = -(-cells // display_factor(cells))
    return int(max(1200, min(wanted, budget_bytes // max(width, 1))))


@dataclass(frozen=True)
class LiveConfig:
    """What a reset builds: the model, the transient run before display, the history kept."""

    params: ModelParameters
    transient: int = 0
    history_rows: int | None = None  # None: history_rows_for(cells)
    road: Road | None = None  # bottlenecks (engine.models.road)
    lane: WordLane | None = None  # run as that lane of an ensemble word (a point of an ensemble sweep)


def chunk_for(sim: Simulation) -> int:
    """Steps of ``sim`` per kernel call (engine.simulation.chunk_steps): an open road's vehicles
    vary, so its chunks are sized for a full road (as engine.runs sizes them)."""
    p = sim.params
    return chunk_steps(p.cells // p.length if sim.open_road else p.vehicles)


def fit_detectors(spec: DetectorSpec | None, cells: int) -> tuple[DetectorSpec | None, str]:
    """``spec`` on a ring of ``cells`` cells: the detectors beyond it dropped, tiles wider than it
    dropped; and what was dropped, said in words ("" when everything fits). None stays None, and
    a spec left with nothing to measure becomes None."""
    if spec is None:
        return None, ""
    kept = tuple(b for b in spec.positions if b < cells)
    dropped = [b for b in spec.positions if b >= cells]
    tiles = spec.tiles if spec.tiles is None or spec.tiles[0] <= cells else None
    notes = []
    if dropped:
        notes.append(
            f"detector{'s' if len(dropped) > 1 else ''} at {', '.join(map(str, dropped))} "
            f"removed: the ring has {cells} cells"
        )
    if tiles != spec.tiles:
        notes.append(f"tiles of {spec.tiles[0]} cells removed: wider than the ring of {cells}")
    fitted = DetectorSpec(kept, spec.window, tiles, spec.records and bool(kept), spec.edie)
    return (None if fitted.empty else fitted), "; ".join(notes)


class LiveWorker(Job):
    """Steps the simulation in chunks between commands, in its thread ``vdr-live``. ``started``
    once the kernels are loaded; ``failed`` when a command fails (the worker goes on); the work
    returns (None) when :meth:`cancel` stops it."""

    running_changed = QtCore.Signal(bool)
    reset_done = QtCore.Signal(object)  # the ModelParameters now live
    stepped = QtCore.Signal(int)  # time after a step, step back or pause
    noise_changed = QtCore.Signal(object)
    notice = QtCore.Signal(str)  # something the user should be told (a ramp ended, a limit hit)
    # The DetectorSpec measured now (None: none), and what had to be dropped to fit the ring ("").
    detectors_changed = QtCore.Signal(object, str)
    # A spec the simulation refused (engine.schema.ParameterError's name and reason: on an open
    # road tiles and a detector at its entry); nothing is measured then.
    detectors_refused = QtCore.Signal(str, str)

    def __init__(
        self, buffer: LiveBuffer, history_budget: int = HISTORY_BUDGET_BYTES, parent=None,
        local: DetectorReadings | None = None,
    ):  # fmt: skip
        super().__init__("vdr-live", parent)
        self.buffer = buffer
        self.local = local if local is not None else DetectorReadings()
        self._spec: DetectorSpec | None = None  # what the detectors measure (kept across resets)
        self.history_budget = history_budget  # bytes of display history (see history_rows_for)
        self.commands: queue.Queue = queue.Queue()
        self._sim: Simulation | None = None
        self._running = False
        self.pacer = Pacer()  # its rate: steps per second; None = as fast as possible
        self._segments = 10
        self._ramp_end: int | None = None  # the step at which a p ramp ends (the run pauses)
        self.stats = {"steps": 0, "busy_s": 0.0}

    def cancel(self):
        """Stop: long work (a reset's transient) checks the flag, the loop wakes for "stop"."""
        super().cancel()
        self.commands.put(("stop",))

    # Commands are (name, args) tuples put by the controller.
    def work(self):
        try:
            # The VDR-TCA's kernels and the diagram's (the GUI follows trajectories: never compile
            # there); the zoo's next, in a job of its own (ZooWarmUp), so that "ready" waits for
            # these alone.
            warm_up(zoo=False)
        except Exception as exc:  # pragma: no cover - a broken install
            raise JobFailed(f"could not compile the engine: {exc}") from exc
        self.started.emit(self, None)
        while not self.stop_requested.is_set():
            running = self._running and self._sim is not None
            wait = None if not running else self._wait()  # None: until a command comes
            try:
                cmd = self.commands.get(block=wait != 0, timeout=wait)
            except queue.Empty:
                cmd = None
            try:
                while cmd is not None:
                    if cmd[0] == "stop":
                        return
                    self._handle(*cmd)
                    cmd = self.commands.get_nowait() if not self.commands.empty() else None
                if not (self._running and self._sim is not None):
                    self.pacer.restart()
                elif self.pacer.rate is None:
                    n = min(self._fast_chunk(), self._steps_to_ramp_end())
                    if n >= 1:
                        self._advance(n)
                else:
                    n = min(self.pacer.due(time.perf_counter()), self._max_chunk(), self._steps_to_ramp_end())
                    if n >= 1:
                        self._advance(n)
                        self.pacer.ran(n)
                if self._running and self._steps_to_ramp_end() == 0:
                    self._ramp_end = None
                    self._cmd_pause()
                    p = self._sim.params.ramp.slowdown_probability(self._sim.time)
                    self.notice.emit(f"The p ramp ended at t = {self._sim.time} (p = {p:g}): paused. Run goes on at p = {p:g}.")
            except Exception as exc:
                self._running = False
                self.running_changed.emit(False)
                self.failed.emit(self, f"{type(exc).__name__}: {exc}\n{traceback.format_exc(limit=3)}")

    def _wait(self) -> float:
        """Seconds until the next step is due (0: now)."""
        if self.pacer.rate is None:
            return 0.0
        return self.pacer.wait(time.perf_counter())

    def _steps_to_ramp_end(self) -> int:
        """Steps left until a p ramp reaches its end (a ramp run stops there, as its figure
        does); a large number when there is none or it has been passed."""
        if self._ramp_end is None or self._sim.time > self._ramp_end:
            return 1 << 62
        return self._ramp_end - self._sim.time

    def _fast_chunk(self) -> int:
        per_step = self.stats["busy_s"] / self.stats["steps"] if self.stats["steps"] else 0
        target = 0.008  # about 8 ms of work per chunk keeps commands and redraws responsive
        n = int(target / per_step) if per_step > 0 else 16
        return max(1, min(n, self._max_chunk()))

    def _max_chunk(self) -> int:
        """Steps per call: a quarter of the ring at most, so most of the history stays readable."""
        sim = self._sim
        return max(1, min(chunk_for(sim), sim.history_capacity // 4))

    def _advance(self, n: int, *, detailed: bool = False):
        sim = self._sim
        direct = self.buffer.factor == 1  # the simulation writes rows straight into the buffer
        if direct:
            self.buffer.reserve(sim.time, n)
        t0 = time.perf_counter()
        record = None
        # an open road's entered, exited and vehicles on the road after each step
        crossings = np.zeros((n, 3), np.int64) if sim.open_road else None
        if detailed and n == 1:
            before = sim.crossed
            record, row = sim.step_detailed(segments=self._segments)
            series = row[None, :]
            if crossings is not None:
                crossings[0] = (sim.crossed[0] - before[0], sim.crossed[1] - before[1], sim.vehicles)
        else:
            series = sim.advance(n, segments=self._segments, boundary=crossings)
        dt = time.perf_counter() - t0
        self.stats["steps"] += n
        self.stats["busy_s"] += dt
        if direct:
            rows = None
        else:  # coarse-grained straight from the simulation's ring (a copy would cost more)
            rows = np.concatenate([coarse_rows(b, self.buffer.factor) for b in sim.history_blocks(last=n)[0]])
        table = series_table(series, sim.params.vehicles, sim.params.cells, self._segments, crossings)
        steps = np.arange(sim.time - n + 1, sim.time + 1, dtype=np.float64)
        names = (*SERIES, *(OPEN_SERIES if sim.open_road else ()))
        s = np.column_stack([steps, *(table[name] for name in names)])
        self.buffer.append(rows, sim.time, s, sim.positions, sim.speeds, record, sim.crossed)
        self._publish_local()

    def _publish_local(self):
        """The detectors' new complete windows and the window still filling to the readings
        buffer; the engine forgets the complete ones (its memory stays that of one window)."""
        det = self._sim.detectors
        if det is None:
            return
        spec = det.spec
        self.local.publish(
            det.points() if spec.positions else None,
            det.tiles(),
            det.records() if spec.records else None,
            det.time,
        )
        det.forget_complete()

    def _attach_detectors(self, spec: DetectorSpec | None, note: str = ""):
        """Measure ``spec`` from now on (None: nothing), fitted to the ring; say so."""
        sim = self._sim
        spec, dropped = fit_detectors(spec, sim.params.cells)
        self._spec = spec
        try:
            sim.attach_detectors(spec)
        except ParameterError as exc:  # (an open road's refusal: the spec is kept for the next reset)
            sim.attach_detectors(None)
            self.local.restart(None, sim.params, sim.time)
            self.detectors_changed.emit(None, "")
            self.detectors_refused.emit(exc.name, exc.reason)
            return
        self.local.restart(spec, sim.params, sim.time)
        self.detectors_changed.emit(spec, "; ".join(t for t in (note, dropped) if t))

    def _restart_local(self):
        """The simulation restarted its detectors (a step back, a new state): so do the views'."""
        det = self._sim.detectors
        if det is not None:
            self.local.restart(det.spec, self._sim.params, det.time)

    def _attach_history(self):
        """Point the simulation's history at the buffer's ring (or a small ring of its own when
        the display is coarse-grained and rows are converted on the way)."""
        sim = self._sim
        if self.buffer.factor == 1:
            sim.record_history(self.buffer.ring.shape[0], out=self.buffer.ring)
        else:  # rows pass through a small full-width ring: a few chunks' worth, at most 64 MB
            sim.record_history(int(max(16, min(2048, (64 << 20) // sim.params.cells))))

    def _record_last_step(self):
        """The detailed record of the step that produced the current state (recomputed exactly,
        the state and noise unchanged)."""
        self.buffer.set_record(self._sim.last_step_record(segments=self._segments))

    def _handle(self, name, *args):
        before = self._sim.params if self._sim is not None else None
        self._dispatch(name, *args)
        # Going back before a noise change brings the earlier noise back: the dock must show it.
        if name != "reset" and self._sim is not None and self._sim.params != before:
            self.buffer.set_params(self._sim.params)  # what the exports record
            self.noise_changed.emit(self._sim.params)

    def _dispatch(self, name, *args):
        """Carry out the command ``name`` (one of :data:`COMMANDS`: its method ``_cmd_<name>``);
        before the first reset only those of :data:`BEFORE_RESET` (the others wait for a
        simulation and are dropped). An unknown name is an error."""
        if name not in COMMANDS:
            raise ValueError(f"unknown live command {name!r}")
        if self._sim is None and name not in BEFORE_RESET:
            return
        getattr(self, f"_cmd_{name}")(*args)

    def _cmd_rate(self, steps_per_second):
        self.pacer.set_rate(steps_per_second)  # also before the first reset: the rate shown is the rate run

    def _cmd_detectors(self, spec):
        if self._sim is None:
            self._spec = spec  # attached at the first reset
        else:
            self._attach_detectors(spec)

    def _cmd_reset(self, config):
        self._reset(config)

    def _cmd_run(self):
        if self._ramp_end is not None and self._sim.time >= self._ramp_end:
            self._ramp_end = None  # run on past a ramp's end when asked to
        self._running = True
        self.running_changed.emit(True)

    def _cmd_pause(self):
        if self._running:
            self._running = False
            self.running_changed.emit(False)
            self._record_last_step()
            self.stepped.emit(self._sim.time)

    def _cmd_step(self, n):
        if self._running:
            self._running = False
            self.running_changed.emit(False)
        left = n
        while left > 1:
            m = min(left - 1, self._max_chunk())
            self._advance(m)
            left -= m
        self._advance(1, detailed=True)
        self.stepped.emit(self._sim.time)

    def _cmd_back(self, n):
        if self._running:
            self._running = False
            self.running_changed.emit(False)
        possible = self._sim.time - self._sim.earliest_rewind_time
        if n > possible:
            self.notice.emit(
                f"Back {n}: the model can go back exactly as far as t = "
                f"{self._sim.earliest_rewind_time} (it keeps at most the last {REWIND_STEPS} steps); "
                f"went back {possible}."
            )
        self._sim.step_back(n)
        self._restart_local()
        self.buffer.truncate(self._sim.time, self._sim.positions, self._sim.speeds, crossed=self._sim.crossed)
        self._record_last_step()
        self.stepped.emit(self._sim.time)

    def _cmd_noise(self, changes):
        self._sim.set_noise(**changes)

    def _cmd_state(self, positions, speeds):
        self._sim.set_state(positions, speeds)
        self._restart_local()
        sim = self._sim
        self.buffer.reset(
            sim.params,
            self.buffer.ring.shape[0],
            sim.time,
            sim.configuration(),
            sim.positions,
            sim.speeds,
            sim.road,
            sim.lane,
            sim.crossed,
        )
        self._attach_history()
        self.stepped.emit(sim.time)

    def _reset(self, config: LiveConfig):
        self._running = False
        self.running_changed.emit(False)
        p = config.params
        rows = config.history_rows or history_rows_for(p.cells, self.history_budget)
        sim = Simulation(p, rewind_steps=REWIND_STEPS, road=config.road, lane=config.lane)
        done = 0
        while done < config.transient:
            if self.stop_requested.is_set():
                return
            m = min(chunk_for(sim), config.transient - done)
            sim.advance(m, series=False)
            done += m
        self._sim = sim
        self._segments = m2_segments(p.cells)
        self._ramp_end = None if p.ramp is None else p.ramp.start_step + p.ramp.duration
        self.stats = {"steps": 0, "busy_s": 0.0}
        self.buffer.reset(
            p, rows, sim.time, sim.configuration(), sim.positions, sim.speeds, sim.road, sim.lane, sim.crossed
        )
        self._attach_history()
        if self._spec is not None or self.local.spec is not None:
            self._attach_detectors(self._spec)  # kept across the reset where they fit the new ring
        self.reset_done.emit(p)
        self.stepped.emit(sim.time)


class ZooWarmUp(Job):
    """Compiles (or loads) the other models' kernels (``engine.warm_up(zoo=True)``, half a
    minute the first time), in its thread ``vdr-warm-zoo``, once the VDR-TCA's are ready: the
    live worker does not wait for it (a zoo model reset before it is done waits for its kernels
    in Numba's compile lock)."""

    def __init__(self, parent=None):
        super().__init__("vdr-warm-zoo", parent)

    def work(self):
        warm_up(zoo=True)


class LiveController(QtCore.QObject):
    """The GUI's handle on the live simulation: starts and stops the worker, forwards commands.

    Owns the worker (and so its thread); no widgets. Signals are re-emitted in the GUI thread.
    """

    started = QtCore.Signal()  # the kernels are loaded: commands run
    failed = QtCore.Signal(str)
    running_changed = QtCore.Signal(bool)
    reset_done = QtCore.Signal(object)
    stepped = QtCore.Signal(int)
    noise_changed = QtCore.Signal(object)
    notice = QtCore.Signal(str)
    detectors_changed = QtCore.Signal(object, str)  # the DetectorSpec measured now, what was dropped
    detectors_refused = QtCore.Signal(str, str)  # a spec the simulation refused: the field, the reason

    def __init__(self, parent=None, history_budget: int = HISTORY_BUDGET_BYTES):
        super().__init__(parent)
        self.buffer = LiveBuffer()
        self.local = DetectorReadings()  # the detectors' readings (vdrgui.workers.detectors)
        self.is_ready = False
        self.running = False
        self.params: ModelParameters | None = None
        self._worker = LiveWorker(self.buffer, history_budget, parent=self, local=self.local)
        self._worker.started.connect(self._on_started)
        self._worker.failed.connect(self._on_failed)
        self._worker.running_changed.connect(self._on_running)
        self._worker.reset_done.connect(self._on_reset)
        self._worker.stepped.connect(self.stepped)
        self._worker.noise_changed.connect(self._on_noise)
        self._worker.notice.connect(self.notice)
        self._worker.detectors_changed.connect(self.detectors_changed)
        self._worker.detectors_refused.connect(self.detectors_refused)
        self._zoo = ZooWarmUp(parent=self)
        self._shut_down = False
        # Started by start(): the window first, then the engine (loading or compiling the
        # kernels holds the interpreter lock in bursts and would slow the first paint).
        # Commands sent before wait in the queue.

    def start(self):
        """Start the worker thread (once; not after shutdown)."""
        if not self._shut_down and not self._worker.is_running():
            self._worker.start()

    # -- slots relaying the worker's signals -------------------------------------------------
    def _on_started(self, _worker, _initial):
        self.is_ready = True
        if not self._shut_down:
            self._zoo.start()
        self.started.emit()

    def _on_failed(self, _worker, message: str):
        self.failed.emit(message)

    def _on_running(self, running: bool):
        self.running = running
        self.running_changed.emit(running)

    def _on_reset(self, params):
        self.params = params
        self.reset_done.emit(params)

    def _on_noise(self, params):
        self.params = params
        self.noise_changed.emit(params)

    # -- commands ----------------------------------------------------------------------------
    def _send(self, *cmd):
        self._worker.commands.put(cmd)

    def reset(self, config: LiveConfig):
        self._send("reset", config)

    def run(self):
        self._send("run")

    def pause(self):
        self._send("pause")

    def toggle(self):
        self.pause() if self.running else self.run()

    def step(self, n: int = 1):
        """Run ``n`` >= 1 steps, then pause."""
        self._send("step", step_count("n", n))

    def step_back(self, n: int = 1):
        """Go ``n`` >= 1 steps back, exactly (as far as the rewind horizon allows)."""
        self._send("back", step_count("n", n))

    def set_noise(self, **changes):
        self._send("noise", changes)

    def set_rate(self, steps_per_second: float | None):
        self._send("rate", steps_per_second)

    def set_detectors(self, spec: DetectorSpec | None):
        """Measure with ``spec`` (an engine.measure.detectors.DetectorSpec; None: no detectors) from the
        current step on, and after every reset where it fits the ring (``detectors_changed``
        answers with what is measured)."""
        self._send("detectors", spec)

    def set_state(self, positions, speeds):
        """Replace the configuration (a hand-made one, for teaching and tests); pauses first."""
        self._send("pause")
        self._send("state", np.asarray(positions), np.asarray(speeds))

    @property
    def stats(self) -> dict:
        return dict(self._worker.stats)

    @property
    def commands_waiting(self) -> int:
        """Commands sent and not yet taken by the worker (0: it has taken every one; it may
        still be carrying out the last, a reset's transient say)."""
        return self._worker.commands.qsize()

    def shutdown(self, timeout_ms: int | None = None) -> bool:
        """Stop the worker and wait for its thread (by default as long as it takes: a first
        compile cannot be interrupted). Returns True if it ended."""
        self._shut_down = True
        zoo_ended = self._zoo.wait(timeout_ms) if self._zoo.is_running() else True  # (a compile cannot be interrupted)
        if not self._worker.is_running():
            return zoo_ended
        self._worker.cancel()
        return self._worker.wait(timeout_ms) and zoo_ended
