"""The Numba kernels, private to the engine: they assume validated input and are reached through
engine.simulation.Simulation, engine.runs.run and engine.sweep.runner.run_sweep.

    layout      the kernels' interface as plain numbers (numba-free): the rules by name with
                their codes and parameter slots, the road's layout
    vdr         the VDR-TCA's rules R1-R4, both noise streams, the per-step measurements, M2,
                the joint counts and the local detectors' hook (local_after)
    vdr_naive   its pure-Python twin, for the tests (bit for bit)
    zoo         the zoo's driver and one function per rule (a zoo entry names its rule in layout)
    zoo_naive   their pure-Python twins
    plugin      a model plugin's rule: the kernel interface (PLUGIN_API 1, uniform) and the zoo's
                driver copied per rule (advance_for)
    open_naive  the open road's pure-Python twin (the zoo's rules through the ghost, the entry,
                the exit, the on-ramp, the sequential updates' boundary steps)

Importing this package loads nothing; vdr and zoo load numba.
"""
