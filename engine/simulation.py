"""One lattice of any model evolving in time: state, chunked stepping, history, inspection, rewind.

Owns the initial conditions, the derivation of the random streams from a seed, the noise table fed
to the VDR-TCA's kernel (including a p schedule), the bounded time-space history, the per-vehicle
record of a detailed step and exact step-back through checkpoints. It never loops over steps in
Python: every call hands whole chunks to the model's kernel (engine.models: the VDR-TCA's is
:func:`engine.kernels.vdr.advance`, every other model's :func:`engine.kernels.zoo.advance`).

Must not import Qt, pyqtgraph or vdrgui.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from engine import models
from engine.kernels import vdr
from engine.kernels.layout import PLUGIN_RULE, RULES
from engine.models import ModelParameters, RuleParameters
from engine.models.road import NO_ROAD, Road
from engine.schema import ParameterError

#: Steps a run can make: the noise counter holds the step in 32 bits (engine.kernels.vdr).
MAX_STEPS = 2**32 - 1

#: Vehicle-updates per kernel call, about 1-5 ms of work: the unit of progress and cancel.
CHUNK_UPDATES = 2_000_000

#: At most this many steps per kernel call: the per-step series of a chunk (32 bytes a step)
#: stays within 2 MB, in cache, instead of tens of MB of fresh pages on sparse rings (page faults
#: that two sweep threads would queue for in the same process).
CHUNK_MAX_STEPS = 1 << 16


def step_count(name: str, n, least: int = 1) -> int:
    """``n`` as a step count of at least ``least``: an integer, not a bool (True is no count)."""
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < least:
        raise ValueError(f"{name} must be an integer >= {least}, got {n!r}")
    return int(n)


def chunk_steps(vehicles: int, limit: int | None = None) -> int:
    """Steps per kernel call for ``vehicles`` vehicles (at least 1, at most ``limit`` >= 1)."""
    steps = max(1, min(CHUNK_UPDATES // max(vehicles, 1), CHUNK_MAX_STEPS))
    return steps if limit is None else min(steps, step_count("limit", limit, 1))


#: An open road's chunks are sized for at least this many vehicles (:meth:`Simulation.chunk_steps`):
#: it gains at most about two a step (the entry and an on-ramp), so a chunk of m steps makes at
#: most m (n + 2 m) updates, a few times CHUNK_UPDATES at most.
OPEN_CHUNK_VEHICLES = 1414


def derive_streams(seed: int) -> tuple[np.random.Generator, np.uint64]:
    """The placement generator and the noise key of a run with this seed.

    Both come from ``numpy.random.SeedSequence(seed)``: its first child seeds the NumPy generator
    that places the vehicles, its second child gives the 64-bit key of the kernel's noise stream.
    """
    placement, noise = np.random.SeedSequence(seed).spawn(2)
    return np.random.default_rng(placement), np.uint64(noise.generate_state(1, np.uint64)[0])


def initial_state(params) -> tuple[np.ndarray, np.ndarray]:
    """Positions (int32[N], ring order, ascending: each vehicle's rear cell) and speeds (int32[N])
    at t = 0, for vehicles of ``params.length`` cells.

    random: N places drawn uniformly among the arrangements of N vehicles (N of the K - N (len - 1)
    slots, then spread by len - 1 each); homogeneous: floor(i K / N); jam: i len from cell 0;
    tcaplus: TCA+'s homogeneous, a vehicle every vmax + len cells from cell 0 while they fit, the
    surplus at random free places (drawn as the random start is, in the room left)."""
    k_cells, n, length = params.cells, params.vehicles, params.length
    rng, _ = derive_streams(params.seed)
    if params.init == "homogeneous":
        x = (np.arange(n, dtype=np.int64) * k_cells) // max(n, 1)
    elif params.init == "jam":
        x = np.arange(n, dtype=np.int64) * length
    elif params.init == "tcaplus":
        x = _tcaplus_start(rng, k_cells, n, length, params.vmax)
    else:
        slots = np.sort(rng.choice(k_cells - n * (length - 1), size=n, replace=False))
        x = slots + np.arange(n, dtype=np.int64) * (length - 1)
    v0 = params.vmax if params.v0 == "vmax" else 0
    return x.astype(np.int32), np.full(n, v0, np.int32)


def _tcaplus_start(rng, k_cells, n, length, vmax) -> np.ndarray:
    """TCA+'s 'homogeneous' start: a vehicle every vmax + len cells from cell 0, as many as fit
    (floor(K / (vmax + len))), the others at random free places (for vehicles of one cell, N minus
    those of the free cells drawn uniformly, as TCA+ does)."""
    spacing = vmax + length
    base = np.arange(min(n, k_cells // spacing), dtype=np.int64) * spacing
    surplus = n - base.size
    if surplus == 0:
        return base
    starts = base + length  # the free run after each regular vehicle, up to the next one
    sizes = np.diff(np.append(base, k_cells)) - length
    capacity = sizes // length
    if base.size == 0 or capacity.sum() < surplus:
        raise ParameterError(
            "init",
            f"TCA+'s homogeneous start places at most {base.size + int(capacity.sum())} vehicles of "
            f"{length} cells on {k_cells} cells with vmax = {vmax}, got {n}",
        )
    runs = rng.choice(np.repeat(np.arange(base.size), capacity), size=surplus, replace=False)
    extra = [
        starts[j]
        + np.sort(rng.choice(sizes[j] - m * (length - 1), size=m, replace=False))
        + np.arange(m) * (length - 1)
        for j, m in enumerate(np.bincount(runs, minlength=base.size))
        if m
    ]
    return np.sort(np.concatenate([base, *extra]))


def rule_vector(params: RuleParameters) -> np.ndarray:
    """The parameter vector engine.kernels.zoo's kernel of the model's rule takes: the entry's
    values (engine.models.zoo) in the order of the rule's slots (engine.kernels.layout.RULES)."""
    spec = params.spec
    values = spec.vector(params)
    slots = spec.plugin.slots() if spec.plugin is not None else RULES[spec.rule].slots
    if spec.plugin is not None and not slots:  # (a plugin's rule gets at least one number: engine.kernels.plugin)
        return np.zeros(1, np.float64)
    return np.array([values[slot] for slot in slots], np.float64)


def plugin_driver(model: models.Model):
    """The driver of a plugin's model (engine.kernels.plugin: engine.kernels.zoo.advance's
    arguments), its rule imported and the driver made on first use."""
    from engine.kernels import plugin

    return plugin.advance_for(model.plugin.kernel_rule(), len(model.plugin.slots()))


def kernel_stream(params: ModelParameters) -> int:
    """The kernel's code for the run's random stream (``params.rng``)."""
    return vdr.STREAM_FAST if params.rng == "fast" else vdr.STREAM_REFERENCE


@dataclass(frozen=True)
class WordLane:
    """Lane ``lane`` of the ensemble word whose seed is ``word_seed`` (engine.ensemble.words): a
    scalar run given it draws its noise as that lane does (the word stream of
    engine.kernels.vdr, keyed as the word is: ``derive_streams(word_seed)``'s key), its vehicles
    placed from its own seed as before. So it is, bit for bit, that lane's run."""

    word_seed: int
    lane: int

    def __post_init__(self):
        for name, value, top in (
            ("word_seed", self.word_seed, 2**64 - 1),
            ("lane", self.lane, vdr.WORD_LANES - 1),
        ):
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or not 0 <= value <= top:
                raise ParameterError(name, f"must be an integer in [0, {top}], got {value!r}")
        object.__setattr__(self, "word_seed", int(self.word_seed))
        object.__setattr__(self, "lane", int(self.lane))

    def __str__(self) -> str:
        return f"word seed {self.word_seed}, lane {self.lane}"


def replays_a_lane(params, road: Road | None = None) -> bool:
    """Whether a scalar run of ``params`` (on ``road``) can be an ensemble word's lane
    (:class:`WordLane`): the word stream is the VDR-TCA kernel's, without a road. A zoo model's
    lane (engine.ensemble.words.lane_rule) is re-run alone in an otherwise empty word."""
    return isinstance(params, ModelParameters) and (road is None or road.empty)


def noise_table(params: ModelParameters, first_step: int, nsteps: int) -> np.ndarray:
    """p' by previous speed for steps ``first_step .. first_step + nsteps - 1`` (1-based).

    Returns float64[1, vmax + 1] when the noise is constant over those steps, otherwise
    float64[nsteps, vmax + 1] (one row per step, the ramp applied to p_v for v >= 1).
    """
    base = np.array(params.p_by_speed, np.float64)
    ramp = params.ramp
    if ramp is None:
        return base[None, :]
    steps = np.arange(first_step, first_step + nsteps, dtype=np.float64)
    frac = np.clip((steps - ramp.start_step) / ramp.duration, 0.0, 1.0)
    p = ramp.p_start + (ramp.p_end - ramp.p_start) * frac
    table = np.repeat(base[None, :], nsteps, axis=0)
    table[:, 1:] = p[:, None]
    return table


@dataclass(frozen=True)
class StepRecord:
    """What every rule did to every vehicle in one step (for the lattice inspector).

    All arrays have shape (N,) and are indexed by vehicle (ring order).

    Attributes
    ----------
    step : int
        The step this record describes (t); the state after it is the current state.
    position_before, position_after : int32
        x_i(t-1) and x_i(t).
    speed_before : int32
        v_i(t-1).
    space_gap : int64
        g_s(t-1), the gap R2 used.
    p_prime : float64
        The noise R1 chose (p_{v_i(t-1)}).
    xi : float64
        The uniform number R3 compared with p'.
    speed_after_r2 : int64
        min(v_i(t-1) + 1, g_s(t-1), vmax).
    r3_fired : bool
        xi < p' (R3 applied; it slows the vehicle when its R2 speed is positive).
    speed_after : int32
        v_i(t).
    case : int64 or None
        For a model of the zoo (engine.kernels.zoo): the case of its rule each vehicle was in, an index
        into ``case_names``; ``speed_after_r2`` is then its speed before the rule's random part,
        ``r3_fired`` whether that fired, ``xi`` its (main) draw, and ``p_prime`` NaN.
    case_names : tuple of str
        The names of the model's cases (engine.models: Model.cases).
    draws : bool
        False for a plugin's model: the kernel interface 1 (engine.kernels.plugin) records only
        the rule's new speed, so ``speed_after_r2`` is that speed, ``xi`` NaN and ``r3_fired``
        False, none of them the rule's own parts.
    entered : int
        On an open road: the vehicles that entered in the step (at cell 0, or by an on-ramp),
        which the arrays do not hold; a vehicle whose ``position_after`` + length - 1 is past the
        last cell left the road in the step.
    """

    step: int
    position_before: np.ndarray
    position_after: np.ndarray
    speed_before: np.ndarray
    space_gap: np.ndarray
    p_prime: np.ndarray
    xi: np.ndarray
    speed_after_r2: np.ndarray
    r3_fired: np.ndarray
    speed_after: np.ndarray
    case: np.ndarray | None = None
    case_names: tuple = ()
    draws: bool = True
    entered: int = 0

    @property
    def slowed_by_r3(self) -> np.ndarray:
        """bool[N]: R3 lowered the speed (it fired and the R2 speed was positive)."""
        return self.r3_fired & (self.speed_after_r2 > 0)

    def case_labels(self) -> np.ndarray:
        """str[N]: the paper's case (section IV.B) of every vehicle, '1', '2', '3', '4a' or '4b'
        (the same rule as :func:`case_label`, vectorised); for a model of the zoo, the name of
        its rule's case."""
        if self.case is not None:
            return np.array(self.case_names, dtype=object)[self.case].astype(str)
        v, g = self.speed_before, self.space_gap
        return np.select([(v == 0) & (g == 0), v == 0, g == 0, v < g], ["1", "2", "3", "4a"], "4b")


def case_label(speed_before: int, space_gap: int) -> str:
    """The paper's case for a vehicle with v(t-1) = ``speed_before`` and g_s(t-1) = ``space_gap``."""
    if speed_before == 0:
        return "1" if space_gap == 0 else "2"
    if space_gap == 0:
        return "3"
    return "4a" if speed_before < space_gap else "4b"


@dataclass(frozen=True)
class _Checkpoint:
    time: int
    x: np.ndarray
    v: np.ndarray
    aux: np.ndarray
    params: ModelParameters | RuleParameters
    crossed: tuple = (0, 0, 0)  # an open road's vehicles entered, exited and merged so far


class Simulation:
    """A ring lattice that steps in chunks and remembers enough to show and rewind its past.

    Parameters
    ----------
    params : ModelParameters
        The model; the noise (``p_by_speed``, ``ramp``) can later be changed with
        :meth:`set_noise`, everything else needs a new Simulation.
    history_rows : int
        Rows of time-space history kept (a ring buffer of uint8[history_rows, K]); 0 keeps none.
    rewind_steps : int
        How many past steps :meth:`step_back` can undo exactly; 0 disables it. Costs a checkpoint
        of the state every ``checkpoint_interval`` steps.
    road : engine.models.road.Road, optional
        Bottlenecks (a traffic light, a slow zone) for the models that take them
        (``Model.bottlenecks``); refused with a ParameterError otherwise.
    lane : WordLane, optional
        Run as that lane of an ensemble word: the noise is the word stream (the VDR-TCA without
        a road only; ``params.rng`` is then not used).
    """

    def __init__(
        self,
        params: ModelParameters,
        *,
        history_rows: int = 0,
        rewind_steps: int = 0,
        checkpoint_interval: int = 256,
        road: Road | None = None,
        lane: WordLane | None = None,
    ):
        if history_rows < 0 or rewind_steps < 0 or checkpoint_interval < 1:
            raise ValueError("history_rows and rewind_steps must be >= 0, checkpoint_interval >= 1")
        self._params = params
        self._model = models.of(params)
        self._road = NO_ROAD if road is None else road
        models.check_road(self._road, params)
        self._road_vector = self._road.vector()
        self._open_vectors = self._road.open_vectors()
        if lane is not None and not replays_a_lane(params, self._road):
            raise ParameterError("lane", "an ensemble word's lane is a run of the VDR-TCA without a road")
        self._lane = lane
        self._open = self._road.open
        self._crossed = (0, 0)  # an open road's vehicles entered and exited so far
        x, v = initial_state(params)
        self._load(x, v, np.zeros_like(v), merged=0)  # aux: the rule's per-vehicle state (engine.kernels.zoo)
        _, self._key = derive_streams(params.seed if lane is None else lane.word_seed)
        self._time = 0
        self._history = vdr.empty_history()
        self._history_first = 0  # earliest step whose row is still valid
        self.record_history(history_rows)
        self._rewind_steps = rewind_steps
        self._checkpoint_interval = checkpoint_interval
        self._checkpoints: deque[_Checkpoint] = deque()
        if rewind_steps:
            self._checkpoint()
        self._detectors = None

    # -- state -------------------------------------------------------------------------------
    def _load(self, x, v, aux, merged: int) -> None:
        """Make (x, v, aux) the state: on a ring the arrays themselves; on an open road copies in
        the middle of the kernel's buffers (engine.kernels.open), ``_x`` ... their views, with the
        on-ramp's count of merges so far ``merged``."""
        if not self._open:
            self._x, self._v, self._aux = x, v, aux
            return
        from engine.kernels import open as open_kernel

        cap = open_kernel.capacity(self._params.cells, self._params.length)
        n = x.shape[0]
        self._buffers = tuple(np.zeros(cap, np.int32) for _ in range(3))
        self._span = np.array([(cap - n - 1) // 2, n, merged], np.int64)
        for buf, values in zip(self._buffers, (x, v, aux), strict=True):
            buf[self._span[0] : self._span[0] + n] = values
        self._views()

    def _views(self) -> None:
        s, n = int(self._span[0]), int(self._span[1])
        self._x, self._v, self._aux = (buf[s : s + n] for buf in self._buffers)

    @property
    def open_road(self) -> bool:
        """Whether the road is open (engine.models.road: vehicles enter and leave)."""
        return self._open

    @property
    def vehicles(self) -> int:
        """The vehicles on the road now (on a ring always ``params.vehicles``)."""
        return int(self._x.shape[0])

    def chunk_steps(self, limit: int | None = None) -> int:
        """Steps for the next kernel call (:func:`chunk_steps` for the vehicles on the road now;
        an open road's as if it had at least OPEN_CHUNK_VEHICLES, at most a full road)."""
        n = self.vehicles
        if self._open:
            n = min(max(n, OPEN_CHUNK_VEHICLES), self._params.cells // self._params.length)
        return chunk_steps(n, limit)

    @property
    def merged(self) -> int:
        """The vehicles an on-ramp merged so far (counted among :attr:`crossed`'s entered too)."""
        return int(self._span[2]) if self._open else 0

    @property
    def crossed(self) -> tuple[int, int]:
        """An open road's vehicles entered and exited since the start (an on-ramp's merges count
        as entered); (0, 0) on a ring."""
        return self._crossed

    @property
    def params(self) -> ModelParameters | RuleParameters:
        return self._params

    @property
    def lane(self) -> WordLane | None:
        """The ensemble word's lane this run replays (its noise is that lane's), or None."""
        return self._lane

    @property
    def model(self) -> models.Model:
        return self._model

    @property
    def road(self) -> Road:
        """The bottlenecks (engine.models.road; an empty Road without any)."""
        return self._road

    def _rule(self):
        """The code of the rule that steps this lattice (engine.kernels.layout.RULES), None for the
        VDR-TCA's own kernel (engine.kernels.vdr), which has no bottlenecks: on a road it runs
        engine.kernels.zoo's copy of its rule ("vdr"), bit for bit the same."""
        if self._model.rule is None:
            return None if self._road.empty else RULES["vdr"].code
        if self._model.plugin is not None:  # (its own driver: engine.kernels.plugin)
            return PLUGIN_RULE
        return RULES[self._model.rule].code

    @property
    def time(self) -> int:
        """Steps performed since the initial configuration."""
        return self._time

    @property
    def positions(self) -> np.ndarray:
        """int32[N], a copy: cells of the vehicles in ring order."""
        return self._x.copy()

    @property
    def speeds(self) -> np.ndarray:
        """int32[N], a copy: current speeds v_i(t)."""
        return self._v.copy()

    @property
    def aux(self) -> np.ndarray:
        """int32[N], a copy: the rule's per-vehicle state (a brake light; engine.kernels.zoo)."""
        return self._aux.copy()

    def configuration(self) -> np.ndarray:
        """uint8[K]: 0 for an empty cell, 1 + v for every cell of a vehicle at speed v."""
        row = np.empty(self._params.cells, np.uint8)
        self._render(row)
        return row

    def _render(self, row: np.ndarray) -> None:
        if self._params.length == 1:
            vdr.render_row(self._x, self._v, row)
        else:
            from engine.kernels import zoo

            zoo.render_row(self._x, self._v, self._params.length, row)

    def space_gaps(self) -> np.ndarray:
        """int64[N]: empty cells ahead of every vehicle's front in the current configuration (on an
        open road the front vehicle's: the cells to the road's end)."""
        if self._x.size == 0:
            return np.zeros(0, np.int64)
        lead = np.roll(self._x, -1).astype(np.int64)
        if self._open:
            lead[-1] = self._params.cells
        return (lead - self._x - self._params.length) % self._params.cells

    # -- local measurements ------------------------------------------------------------------
    @property
    def detectors(self):
        """The attached :class:`engine.measure.detectors.Detectors`, or None."""
        return self._detectors

    def attach_detectors(self, spec):
        """Measure with the detectors, tiles and records of ``spec`` (an
        :class:`engine.measure.detectors.DetectorSpec`) from now on; returns the new
        :class:`engine.measure.detectors.Detectors` (its windows start at the current time). None detaches.
        A step back or a new state restarts them at the new time (what they measured is undone)."""
        from engine.measure.detectors import Detectors

        if spec is None:
            self._detectors = None
            return None
        p = self._params
        if self._open:
            if 0 in spec.positions:
                raise ParameterError("detectors", "boundary 0 is an open road's entry: its crossings are the entered counts")
        # the farthest a vehicle moves in a step: the random-sequential TASEP's may hop N times (on
        # an open road, L + 1 times)
        rs = getattr(p, "update", None) == "random-sequential"
        reach = (p.cells + 1 if self._open else p.vehicles) if rs else max(p.vmax, 1)
        most = p.cells // p.length if self._open else None
        self._detectors = Detectors(spec, p.cells, p.length, self._time, self._x, reach, most_vehicles=most)
        return self._detectors

    def set_noise(self, p_by_speed=None, *, p0=None, p=None, ramp="keep", **own) -> None:
        """Change the noise from the next step on (live); positions and speeds are kept.

        ``p0``, ``p`` and ``own`` (a zoo model's other live parameters: ``p_t``, ``p_s`` ...) by
        name, for the model that has them; ``p_by_speed`` and ``ramp`` are the VDR-TCA's. A name
        the model lacks, or one that is not live (engine.schema: Field.live), is refused with a
        ParameterError naming it."""
        changes = dict(own)
        if p_by_speed is not None:
            changes["p_by_speed"] = tuple(p_by_speed)
        if p0 is not None:
            changes["p0"] = p0
        if p is not None:
            changes["p"] = p
        fields = self._model.fields
        for name in changes:
            if name not in fields:
                raise ParameterError(name, f"is not a parameter of {self._model.name}")
            if not fields[name].live:
                raise ParameterError(name, "applies on Reset, not to a running model")
        if ramp not in ("keep", None) and not self._road.empty:
            raise ParameterError("ramp", "a p schedule and a bottleneck do not go together")
        if ramp != "keep":
            changes["ramp"] = ramp
        new = self._params.with_changes(**changes)
        if new != self._params:
            self._params = new
            if self._rewind_steps:
                self._checkpoint()

    def set_state(self, positions, speeds, *, time: int | None = None) -> None:
        """Replace the configuration (e.g. a hand-made one), keeping the parameters and, unless
        ``time`` is given, the time.

        ``positions`` must be N distinct cells in [0, K) in ring order (ascending after a
        rotation), ``speeds`` N integers in [0, vmax]. ``time``: the step this state is at, so
        that the noise streams (counted by step), a p schedule and a traffic light's phase go on
        from there: another Simulation's state at its time continues that run exactly (for the
        models whose rule keeps no per-vehicle state, ``aux``, which starts at 0 here). Clears
        history and rewind checkpoints.
        """
        x = np.asarray(positions, np.int64)
        v = np.asarray(speeds, np.int64)
        n, k = self._params.vehicles, self._params.cells
        length = self._params.length
        if self._open:  # any number that fits, in road order, none past the end
            n = x.shape[0] if x.ndim == 1 else -1
            if n < 0 or v.shape != (n,) or n * length > k:
                raise ParameterError("vehicles", f"need as many speeds as positions, at most {k // length} of them")
            if n and (x.min() < 0 or x.max() + length > k):
                raise ParameterError("vehicles", f"vehicles of {length} cells must lie on the road's cells [0, {k})")
            if n > 1 and (np.diff(x) < length).any():
                raise ParameterError("vehicles", f"positions must ascend and vehicles of {length} cells not overlap")
        if not self._open and (x.shape != (n,) or v.shape != (n,)):
            raise ParameterError("vehicles", f"need {n} positions and {n} speeds")
        if not self._open and n and (x.min() < 0 or x.max() >= k or np.unique(x).size != n):
            raise ParameterError("vehicles", f"positions must be distinct cells in [0, {k})")
        if not self._open and n > 1 and int((np.diff(np.append(x, x[0])) < 0).sum()) != 1:
            raise ParameterError("vehicles", "positions must be in ring order (ascending from one vehicle)")
        if not self._open and n > 1 and length > 1 and ((np.roll(x, -1) - x) % k < length).any():
            raise ParameterError("vehicles", f"vehicles of {length} cells must not overlap")
        if n and (v.min() < 0 or v.max() > self._params.vmax):
            raise ParameterError("vehicles", f"speeds must be in [0, {self._params.vmax}]")
        if time is not None:
            self._time = step_count("time", time, 0)
            if self._time > MAX_STEPS:
                raise ValueError(f"time must be at most {MAX_STEPS}")
        self._load(x.astype(np.int32), v.astype(np.int32), np.zeros(x.shape[0], np.int32), self.merged)
        self._restart_history()
        if self._rewind_steps:
            self._checkpoints.clear()
            self._checkpoint()
        if self._detectors is not None:
            self._detectors.restart(self._time, self._x)

    # -- stepping ----------------------------------------------------------------------------
    def advance(
        self,
        nsteps: int,
        *,
        series: bool = True,
        joint_pre: np.ndarray | None = None,
        joint_post: np.ndarray | None = None,
        segments: int = 10,
        boundary: np.ndarray | None = None,
        profile: np.ndarray | None = None,
    ) -> np.ndarray:
        """Perform ``nsteps`` steps in one kernel call (callers chunk; see :func:`chunk_steps`).

        Parameters
        ----------
        series : bool
            Return the per-step counts (int64[nsteps, 4], columns ``kernels.SERIES_*``).
        joint_pre, joint_post : int64[vmax + 1, K], optional
            Accumulators of (v(t), g_s(t-1)) and (v(t), g_s(t)) counts, updated in place.
        segments : int
            L for the M2 numerator; must divide K when ``series`` is asked for (a transient
            run without the series does not use it).
        boundary : int64[nsteps, 3], optional
            An open road's: filled with the vehicles entered, exited and on the road after each
            step (engine.kernels.layout ``BOUNDARY_*``).
        profile : int64[K], optional
            An open road's: + 1 for every cell a vehicle occupies after each step (the density
            profile's counts).

        Returns
        -------
        numpy.ndarray
            int64[nsteps, 4] if ``series`` else int64[0, 4].
        """
        nsteps = step_count("nsteps", nsteps, 1)
        if self._time + nsteps > MAX_STEPS:
            raise ValueError(f"a run is limited to {MAX_STEPS} steps (the noise stream's step counter)")
        if series and self._params.cells % segments:  # L is used by M2, a column of the series
            raise ParameterError("segments", f"must divide the number of cells ({self._params.cells})")
        shape = (self._params.vmax + 1, self._params.cells)
        for joint in (joint_pre, joint_post):
            if joint is not None and not (
                isinstance(joint, np.ndarray)
                and joint.shape == shape
                and joint.dtype == np.int64
                and joint.flags.c_contiguous
                and joint.flags.writeable
            ):
                raise ValueError(
                    f"joint counts must be a writeable C-contiguous int64 array of shape {shape}"
                )
        for name, array, shape in (("boundary", boundary, (nsteps, 3)), ("profile", profile, (self._params.cells,))):
            if array is None:
                continue
            if not self._open:
                raise ValueError(f"{name} counts are an open road's")
            if not (isinstance(array, np.ndarray) and array.shape == shape and array.dtype == np.int64
                    and array.flags.c_contiguous and array.flags.writeable):
                raise ValueError(f"{name} counts must be a writeable C-contiguous int64 array of shape {shape}")
        opened = (boundary, profile)
        if self._rewind_steps:
            return self._advance_with_checkpoints(nsteps, series, joint_pre, joint_post, segments, opened)
        return self._advance(nsteps, series, joint_pre, joint_post, segments, opened=opened)

    def _advance(self, nsteps, series, joint_pre, joint_post, segments, detail=None, opened=(None, None)):
        out = np.zeros((nsteps, vdr.SERIES_COLUMNS), np.int64) if series else vdr.empty_series()
        observer = self._detectors
        if observer is None:
            self._call_kernel(nsteps, out, joint_pre, joint_post, segments, detail, vdr.empty_local(), opened)
            return out
        part = observer.max_steps()  # the per-vehicle records' room
        done = 0
        boundary, profile = opened
        while done < nsteps:
            m = min(part, nsteps - done)
            rows = out[done : done + m] if series else out
            crossings = None if boundary is None else boundary[done : done + m]
            self._call_kernel(
                m, rows, joint_pre, joint_post, segments, detail, observer.kernel_state(m), (crossings, profile)
            )
            observer.advanced(m)
            done += m
        return out

    def _rule_parameters(self) -> np.ndarray:
        """The parameter vector of the zoo's and the open road's drivers: the VDR-TCA's noise by
        speed (its rule on a road), else the rule's slots (:func:`rule_vector`)."""
        p = self._params
        return np.asarray(p.p_by_speed, np.float64) if self._model.rule is None else rule_vector(p)

    def _call_open(self, nsteps, measured, opened):
        """``nsteps`` steps of the open road (engine.kernels.open), its crossings counted."""
        from engine.kernels import open as open_kernel

        p = self._params
        boundary, profile = opened
        if boundary is None:
            boundary = np.zeros((nsteps, 3), np.int64)
        out, joint_pre, joint_post, segments, history, det, xi, local = measured
        ends, rates = self._open_vectors
        open_kernel.advance(
            self._rule(),
            *self._buffers,
            self._span,
            p.cells,
            p.length,
            p.vmax,
            self._rule_parameters(),
            kernel_stream(p),
            self._key,
            self._time,
            nsteps,
            out,
            joint_pre,
            joint_post,
            segments,
            history,
            det,
            xi,
            self._road_vector,
            ends,
            rates,
            boundary,
            open_kernel.empty_profile() if profile is None else profile,
            local,
        )
        entered, exited = boundary[:, 0].sum(), boundary[:, 1].sum()
        self._crossed = (self._crossed[0] + int(entered), self._crossed[1] + int(exited))
        self._views()

    def _call_kernel(self, nsteps, out, joint_pre, joint_post, segments, detail, local, opened=(None, None)):
        p = self._params
        det, xi = detail if detail is not None else vdr.empty_detail()
        measured = (
            out,
            vdr.empty_joint() if joint_pre is None else joint_pre,
            vdr.empty_joint() if joint_post is None else joint_post,
            segments,
            self._history,
            det,
            xi,
            local,
        )
        rule = self._rule()
        if self._open:
            self._call_open(nsteps, measured, opened)
        elif rule is None:  # the VDR-TCA
            vdr.advance(
                self._x,
                self._v,
                p.cells,
                p.vmax,
                noise_table(p, self._time + 1, nsteps),
                kernel_stream(p) if self._lane is None else vdr.STREAM_WORD + self._lane.lane,
                self._key,
                self._time,
                nsteps,
                *measured,
            )
        else:
            from engine.kernels import zoo

            advance = zoo.advance if self._model.plugin is None else plugin_driver(self._model)
            advance(
                rule,
                self._x,
                self._v,
                self._aux,
                p.cells,
                p.length,
                p.vmax,
                self._rule_parameters(),
                kernel_stream(p),
                self._key,
                self._time,
                nsteps,
                *measured,
                self._road_vector,
            )
        self._time += nsteps
        rows = self._history.shape[0]
        if rows:
            self._history_first = max(self._history_first, self._time - rows + 1)

    def _advance_with_checkpoints(self, nsteps, series, joint_pre, joint_post, segments, opened=(None, None)):
        parts = []
        left = nsteps
        boundary, profile = opened
        while left:
            to_next = self._checkpoint_interval - self._time % self._checkpoint_interval
            n = min(left, to_next)
            rows = None if boundary is None else boundary[nsteps - left : nsteps - left + n]
            parts.append(self._advance(n, series, joint_pre, joint_post, segments, opened=(rows, profile)))
            left -= n
            if self._time % self._checkpoint_interval == 0:
                self._checkpoint()
        return np.concatenate(parts) if len(parts) > 1 else parts[0]

    def step_detailed(self, segments: int = 10) -> tuple[StepRecord, np.ndarray]:
        """Perform one step and record what each rule did to each vehicle.

        Returns the :class:`StepRecord` and the step's series row (int64[4]).
        """
        if self._params.cells % segments:
            raise ParameterError("segments", f"must divide the number of cells ({self._params.cells})")
        n = self.vehicles
        x_before, v_before = self._x.copy(), self._v.copy()
        if self._open:  # a row for the ghost, and each vehicle's state after the step (engine.kernels.open)
            from engine.kernels.open import DETAIL_V_AFTER, DETAIL_X_AFTER, OPEN_DETAIL_COLUMNS

            det = np.zeros((n + 1, OPEN_DETAIL_COLUMNS), np.int64)
            xi = np.zeros(n + 1, np.float64)
        else:
            det = np.zeros((n, vdr.DETAIL_COLUMNS), np.int64)
            xi = np.zeros(n, np.float64)
        is_vdr = self._model.rule is None
        p_now = np.asarray(noise_table(self._params, self._time + 1, 1)[0]) if is_vdr else None
        entered = self._crossed[0]
        row = self._advance(1, True, None, None, segments, detail=(det, xi))
        entered = self._crossed[0] - entered
        if self._open:
            after = det[:n, DETAIL_X_AFTER].astype(np.int32), det[:n, DETAIL_V_AFTER].astype(np.int32)
            det, xi = det[:n], xi[:n]
        else:
            after = self._x.copy(), self._v.copy()
        if self._rewind_steps and self._time % self._checkpoint_interval == 0:
            self._checkpoint()
        if self._rule() is None:
            fired = det[:, vdr.DETAIL_R3_FIRED].astype(bool)
            case = None
        elif is_vdr:  # its rule in engine.kernels.zoo (on a road): the same record, another layout
            from engine.kernels import zoo

            fired = det[:, zoo.DETAIL_CASE] >= zoo.CASE_FIRED
            case = None
        else:
            from engine.kernels import zoo

            fired = det[:, zoo.DETAIL_CASE] >= zoo.CASE_FIRED
            case = det[:, zoo.DETAIL_CASE] % zoo.CASE_FIRED
        draws = self._model.plugin is None
        if not draws:
            xi = np.full(n, np.nan)
        record = StepRecord(
            step=self._time,
            position_before=x_before,
            position_after=after[0],
            speed_before=v_before,
            space_gap=det[:, vdr.DETAIL_GAP].copy(),
            p_prime=p_now[v_before] if is_vdr else np.full(n, np.nan),
            xi=xi,
            speed_after_r2=det[:, vdr.DETAIL_V_R2].copy(),
            r3_fired=fired,
            speed_after=after[1],
            case=case,
            case_names=self._model.cases,
            draws=draws,
            entered=entered,
        )
        return record, row[0]

    # -- rewind ------------------------------------------------------------------------------
    def _checkpoint(self) -> None:
        if self._checkpoints and self._checkpoints[-1].time == self._time:
            self._checkpoints.pop()
        self._checkpoints.append(
            _Checkpoint(
                self._time, self._x.copy(), self._v.copy(), self._aux.copy(), self._params, (*self._crossed, self.merged)
            )
        )
        horizon = self._time - self._rewind_steps
        while len(self._checkpoints) > 1 and self._checkpoints[1].time <= horizon:
            self._checkpoints.popleft()

    @property
    def earliest_rewind_time(self) -> int:
        """The earliest time :meth:`step_back` can return to."""
        if not self._checkpoints:
            return self._time
        return max(self._checkpoints[0].time, self._time - self._rewind_steps)

    def step_back(self, nsteps: int = 1) -> int:
        """Return exactly to the state ``nsteps`` steps ago (as far as the rewind horizon allows).

        The state is recomputed from the latest checkpoint at or before the target with the same
        noise stream and the noise parameters then in effect, so it is bit for bit the earlier
        state. Returns the number of steps actually undone.
        """
        if not self._rewind_steps:
            raise RuntimeError("this Simulation was created with rewind_steps=0")
        nsteps = step_count("nsteps", nsteps, 0)
        target = max(self._time - nsteps, self.earliest_rewind_time)
        undone = self._time - target
        if undone == 0:
            return 0
        while len(self._checkpoints) > 1 and self._checkpoints[-1].time > target:
            self._checkpoints.pop()
        ckpt = self._checkpoints[-1]
        self._crossed = ckpt.crossed[:2]
        self._load(ckpt.x.copy(), ckpt.v.copy(), ckpt.aux.copy(), merged=ckpt.crossed[2])
        self._params = ckpt.params
        self._time = ckpt.time
        # History rows of the undone steps are stale; rows up to the target are recomputed
        # unchanged (same stream), so only the valid range shrinks.
        history, self._history = self._history, vdr.empty_history()
        observer, self._detectors = self._detectors, None
        if target > self._time:
            self._advance(target - self._time, False, None, None, 1)
        self._history = history
        self._detectors = observer
        if self._history_first > self._time:  # went back beyond the rows the ring still holds
            self._restart_history()
        if observer is not None:
            observer.restart(self._time, self._x)
        return undone

    def last_step_record(self, segments: int = 10) -> StepRecord | None:
        """The record of the step that produced the current state, recomputed exactly.

        The state, time and noise parameters are unchanged afterwards (a noise change made at the
        current time stays in effect). None at t = 0 or beyond the rewind horizon.
        """
        if not self._rewind_steps or self._time == 0 or self.earliest_rewind_time >= self._time:
            return None
        params_now = self._params
        observer, self._detectors = self._detectors, None  # the same step again: not measured twice
        try:
            self.step_back(1)
            record, _ = self.step_detailed(segments)
        finally:
            self._detectors = observer
        if self._params != params_now:
            self._params = params_now
            if self._rewind_steps:
                self._checkpoint()
        return record

    # -- history -----------------------------------------------------------------------------
    @property
    def history_capacity(self) -> int:
        return self._history.shape[0]

    def record_history(self, rows: int, out: np.ndarray | None = None) -> None:
        """Keep the last ``rows`` configurations from now on (0 stops recording and frees it).

        ``out`` (uint8[rows, K], C-contiguous) is used as the ring buffer instead of a new array,
        so a caller (the live view) can read rows without copying: after step t the kernel writes
        row ``t % rows`` and no other.
        """
        if rows < 0:
            raise ValueError("rows must be >= 0")
        if rows == 0:
            self._history = vdr.empty_history()
        elif out is not None:
            if out.shape != (rows, self._params.cells) or out.dtype != np.uint8 or not out.flags.c_contiguous:
                raise ValueError(f"out must be a C-contiguous uint8[{rows}, {self._params.cells}] array")
            self._history = out
        else:
            self._history = np.zeros((rows, self._params.cells), np.uint8)
        self._restart_history()

    def _restart_history(self) -> None:
        """The history starts again at the current configuration (same ring)."""
        self._history_first = self._time
        if self._history.shape[0]:
            self._render(self._history[self._time % self._history.shape[0]])

    def history(self, last: int | None = None) -> tuple[np.ndarray, int]:
        """The most recent rows of the time-space diagram, oldest first (a copy).

        Returns
        -------
        rows : uint8[n, K]
            Row ``j`` is the configuration after step ``first + j`` (0 empty, 1 + v vehicle).
        first : int
            The step of the first row.
        """
        blocks, first = self.history_blocks(last)
        return np.concatenate(blocks), first

    def history_blocks(self, last: int | None = None) -> tuple[tuple[np.ndarray, ...], int]:
        """As :meth:`history` without copying: the rows as one or two views into the ring
        (oldest first), valid until the next step. For readers of wide lattices, where a copy of
        the rows costs more than the steps that made them."""
        cap = self._history.shape[0]
        if cap == 0:
            return (np.zeros((0, self._params.cells), np.uint8),), self._time
        available = self._time - self._history_first + 1
        n = available if last is None else max(0, min(last, available))
        first = self._time - n + 1
        start = first % cap
        if start + n <= cap:
            return (self._history[start : start + n],), first
        return (self._history[start:], self._history[: start + n - cap]), first
