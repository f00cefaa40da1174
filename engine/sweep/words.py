"""A sweep's runs packed into words of the ensemble kernel (engine.ensemble): 64 runs a task.

:func:`pack` takes a sweep's tasks in their fixed order and puts every run the ensemble kernel
takes (:func:`engine.ensemble.words.refusal`: the VDR-TCA family and the zoo's rules it has,
constant noise, the fast stream, time gaps paired before the move; here also no road and no
local tiles) into words of up to 64 runs of one ring, vmax, measurement and kernel rule, in that
order; the others stay runs of the scalar kernel. Each run keeps its own seed, which places its
vehicles exactly as its scalar run does; word w's noise comes from
``SeedSequence(root_seed, spawn_key=(WORD_KEY, w))`` (:func:`word_seed`), so a word's runs, and
each lane alone, are reproducible from the sweep's root seed.

:func:`plan` is where a sweep's kernel choice is made: ``scalar`` packs nothing, ``ensemble``
every run that fits, ``auto`` the words that also pay (:func:`pays`, a cost model measured on
this machine); a word that does not pay gives its runs back to the scalar kernel but keeps its
index, so a word ``auto`` runs has the seed, and the results, it has under ``ensemble``.

Must not import Qt, pyqtgraph or vdrgui.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from engine.ensemble import words as ensemble
from engine.runs import Cancelled
from engine.simulation import WordLane
from engine.sweep.result import PointResult
from engine.sweep.spec import PointTask, SweepSpec, spawned_seed

#: The first entry of a word seed's spawn key: above every curve index a sweep can have, so a
#: word's seed is never a run's (``spec.point_seed``: spawn_key (curve, point, replica)).
WORD_KEY = 2**32 - 1


def word_seed(root_seed: int, index: int) -> int:
    return spawned_seed(root_seed, WORD_KEY, index)


@dataclass(frozen=True)
class WordTask:
    """Up to 64 runs of a sweep in one word; picklable, self-contained. Run r is lane r."""

    index: int
    seed: int
    tasks: tuple

    @property
    def work(self) -> int:
        return sum(t.work for t in self.tasks)

    @property
    def curve(self) -> int:
        """Its first run's curve: where engine.sweep.spec.run_order puts the word."""
        return self.tasks[0].curve


def fits(task: PointTask) -> bool:
    """Whether the ensemble kernel runs ``task``. Never a run on a road: a bottleneck, and an
    open road, whose lanes would each need their own entry and exit (a varying number of vehicles,
    which the word's fixed bit planes of a ring cannot hold, and boundary draws that are not the
    word's shared random words), stay on the scalar kernel, whose open-road step is the reference
    (docs/conventions.md, "Open roads")."""
    return (
        task.road is None
        and task.local_tiles is None
        and ensemble.refusal(task.params, task.measurement) is None
    )


#: The cost model behind ``auto``, in ns per step (benchmarks/bench_ensemble.py, "crossover",
#: on the 2-core AMD EPYC of docs/performance.md): a scalar run costs about
#: RUN_NS + VEHICLE_NS max(N, 1), a word about CELL_NS (K + vmax), CELL_NS being the cost of a
#: cell-word when some lane's noise needs random words and when none does (p' in {0, 1}).
#: Measured with distributions (``--crossover --distributions``), a scalar run's vehicle costs
#: VEHICLE_NS_JOINT, and a word's joint counts add JOINT_CELL_NS a cell-word and JOINT_GAP_NS a
#: gap counted one by one (about N (1 - k) a lane: the vehicles with a free cell ahead).
RUN_NS, VEHICLE_NS, VEHICLE_NS_JOINT = 250.0, 1.3, 1.5
CELL_NS = {"random": 25.0, "none": 17.0}
JOINT_CELL_NS, JOINT_GAP_NS = 10.0, 5.5


def _noise(params) -> tuple[float, ...]:
    """Every probability the ensemble draws of a run fire with (engine.ensemble.words.lane_rule)."""
    _, by_speed, second = ensemble.lane_rule(params)
    return (*by_speed, second)


def pays(word: WordTask) -> bool:
    """Whether ``word`` costs less on the ensemble kernel than its runs on the scalar one."""
    first = word.tasks[0].params
    joint = word.tasks[0].measurement.distributions
    random = any(0.0 < p < 1.0 for t in word.tasks for p in _noise(t.params))
    cells = first.cells + first.vmax
    ensemble = CELL_NS["random" if random else "none"] * cells
    vehicle = VEHICLE_NS
    if joint:
        gaps = sum(t.params.vehicles * (1 - t.params.vehicles / first.cells) for t in word.tasks)
        ensemble += JOINT_CELL_NS * cells + JOINT_GAP_NS * gaps
        vehicle = VEHICLE_NS_JOINT
    scalar = sum(RUN_NS + vehicle * max(t.params.vehicles, 1) for t in word.tasks)
    return ensemble < scalar


def plan(spec: SweepSpec) -> tuple[list[WordTask], list[PointTask]]:
    """The words the sweep ``spec`` runs on the ensemble kernel (``spec.kernel``) and the runs
    left to the scalar kernel."""
    tasks = spec.tasks()
    if spec.kernel == "scalar":
        return [], tasks
    return pack(tasks, spec.base.seed, paying=spec.kernel == "auto")


def pack(
    tasks: Sequence[PointTask], root_seed: int, paying: bool = False
) -> tuple[list[WordTask], list[PointTask]]:
    """The words of ``tasks`` (those that fit, grouped by ring, vmax, kernel rule and measurement,
    64 at most in task order; with ``paying``, only the words that :func:`pays`) and the tasks
    left to the scalar kernel."""
    groups: dict[tuple, list[PointTask]] = {}
    rest = []
    for task in tasks:
        if fits(task):
            rule = ensemble.lane_rule(task.params)[0]
            groups.setdefault((task.params.cells, task.params.vmax, rule, task.measurement), []).append(task)
        else:
            rest.append(task)
    words = []
    index = 0
    for runs in groups.values():
        for a in range(0, len(runs), ensemble.LANES):
            word = WordTask(index, word_seed(root_seed, index), tuple(runs[a : a + ensemble.LANES]))
            index += 1
            if paying and not pays(word):
                rest.extend(word.tasks)
            else:
                words.append(word)
    return words, rest


def run_word(word: WordTask, should_stop=None, on_chunk=None) -> list[PointResult]:
    """Every run of ``word``, lane r's as run r's PointResult; raises Cancelled when stopped."""
    lanes = [t.params for t in word.tasks]
    summaries = ensemble.run_word(lanes, word.tasks[0].measurement, word.seed, should_stop, on_chunk)
    if summaries is None:
        raise Cancelled
    return [
        PointResult(t.curve, t.point, t.replica, t.params, s, lane=WordLane(word.seed, r))
        for r, (t, s) in enumerate(zip(word.tasks, summaries, strict=True))
    ]
