"""A video of the live run from its current state (:class:`VideoJob`, engine.files.video), in a job of
its own.
"""

from __future__ import annotations

import numpy as np

from engine.files.video import record_run
from engine.runs import Cancelled
from engine.simulation import Simulation

from .jobs import Job, JobFailed


class VideoJob(Job):
    """A video of the live run from its current state on (engine.files.video.record_run), in a thread of
    its own (``vdr-video``): a new Simulation of ``params`` (on ``road``) put in the state
    (``positions``, ``speeds``), never the live worker's. ``progress(job, frames done, frames)``; ``returned(job,
    Recording)``, or ``returned(job, None)`` after a cancel (no file is left); ``failed(job,
    message)`` with one line (a bad file name or folder, a full disk)."""

    def __init__(
        self,
        params,
        positions,
        speeds,
        path,
        *,
        kind: str,
        steps: int,
        every: int,
        fps: float,
        time: int = 0,
        road=None,
        lane=None,
        detectors=(),
        parent=None,
    ):
        super().__init__("vdr-video", parent)
        self.road = road  # the live run's bottlenecks (engine.models.road), None: none
        self.lane = lane  # the ensemble word's lane it replays (engine.simulation.WordLane), None: none
        self.detectors = tuple(detectors)  # cell boundaries marked on the ring
        self.time = time  # the live run's step of that state: the frames count from it
        self.params, self.path = params, path
        self.positions, self.speeds = np.asarray(positions).copy(), np.asarray(speeds).copy()
        self.kind, self.steps, self.every, self.fps = kind, steps, every, fps

    def work(self):
        self.started.emit(self, None)
        sim = Simulation(self.params, road=self.road, lane=self.lane)
        sim.set_state(self.positions, self.speeds, time=self.time)  # the live run goes on
        try:
            return record_run(
                sim,
                self.steps,
                self.path,
                kind=self.kind,
                fps=self.fps,
                every=self.every,
                first_step=self.time,
                detectors=self.detectors,
                progress=lambda done, total: self.progress.emit(self, done, total),
                should_stop=self.stop_requested.is_set,
            )
        except Cancelled:
            return None
        except (ValueError, OSError) as exc:
            raise JobFailed(str(exc).splitlines()[0] if str(exc) else type(exc).__name__) from None
