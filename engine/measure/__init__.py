"""What a run measures, from the kernels' counts.

    measurement   Measurement (transient, window, M2 segments, time-gap pairing), m2_segments
    observables   Tally, Summary, SCALARS, SERIES, the distributions
    detectors     DetectorSpec, Detectors: point detectors, Edie tiles, vehicle records
    analysis      curve math: capacity, bounds, hysteresis, wave speed, M2 transitions
    diagram       reading time-space diagrams: trajectories, vehicle index, coarse rows

This package re-exports nothing: import from the module that owns a name.
"""
