"""Density sweeps: a family of curves over a range of densities, with replicas.

``spec`` says what a sweep is (and parses it), ``result`` holds what it measured, ``runner`` runs it
on a pool of threads, ``backends`` runs it there or on Dask distributed (one interface),
``process`` is the body of the app's worker process that runs one, ``progress`` the time left
that the command line and the app's docks show while one runs, ``derived`` the values derived
from a result (capacities, wave speed, hysteresis, regimes; a phase cell's) and their words. This
package re-exports nothing: import from the module that owns a name.

Must not import Qt, pyqtgraph or vdrgui.
"""
