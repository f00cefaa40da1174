"""Density sweeps: a family of curves over a range of densities, with replicas.

``spec`` says what a sweep is (and parses it), ``result`` holds what it measured, ``runner`` runs it
on a pool of threads (engine.compute runs it there or elsewhere), ``progress`` the time left
that the command line and the app's docks show while one runs, ``derived`` the values derived
from a result (capacities, wave speed, hysteresis, regimes; a phase cell's) and their words,
``words`` a sweep's runs packed 64 to a word of the ensemble kernel (engine.ensemble). This
package re-exports nothing: import from the module that owns a name.

Must not import Qt, pyqtgraph or vdrgui.
"""
