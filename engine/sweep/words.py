"""A sweep's runs packed into words of the ensemble kernel (engine.ensemble): 64 runs a task.

:func:`pack` takes a sweep's tasks in their fixed order and puts every run the ensemble kernel
takes (:func:`engine.ensemble.words.refusal`: the VDR-TCA family, constant noise, no
distributions; here also no road and no local tiles) into words of up to 64 runs of one ring
and vmax, in that order; the others stay runs of the scalar kernel. Each run keeps its own seed,
which places its vehicles exactly as its scalar run does; word w's noise comes from
``SeedSequence(root_seed, spawn_key=(WORD_KEY, w))`` (:func:`word_seed`), so a word's runs, and
each lane alone, are reproducible from the sweep's root seed.

Must not import Qt, pyqtgraph or vdrgui.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from engine.ensemble import words as ensemble
from engine.runs import Cancelled
from engine.simulation import WordLane
from engine.sweep.result import PointResult
from engine.sweep.spec import PointTask, spawned_seed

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


def fits(task: PointTask) -> bool:
    """Whether the ensemble kernel runs ``task``."""
    return (
        task.road is None
        and task.local_tiles is None
        and ensemble.refusal(task.params, task.measurement) is None
    )


def pack(tasks: Sequence[PointTask], root_seed: int) -> tuple[list[WordTask], list[PointTask]]:
    """The words of ``tasks`` (those that fit, grouped by ring, vmax and measurement, 64 at most
    in task order) and the tasks left to the scalar kernel."""
    groups: dict[tuple, list[PointTask]] = {}
    rest = []
    for task in tasks:
        if fits(task):
            groups.setdefault((task.params.cells, task.params.vmax, task.measurement), []).append(task)
        else:
            rest.append(task)
    words = []
    for runs in groups.values():
        for a in range(0, len(runs), ensemble.LANES):
            index = len(words)
            words.append(WordTask(index, word_seed(root_seed, index), tuple(runs[a : a + ensemble.LANES])))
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
