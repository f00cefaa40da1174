"""Every file in and out: strict reading, the codecs, CSV tables and sidecars, atomic writing,
saved sweeps and phase diagrams, presets, videos, and the writer of each set of files.

    strict    FileFormatError, bounded reading of regular files, strict JSON in and out, the
              loaders' field checks (checked_*)
    codecs    parameters, measurement, sweep spec, road, detector spec <-> JSON objects
    tables    the text of every CSV table (series, sweep, histograms, time-space, a sweep's local
              points; a run's local tables by engine.measure.detectors.LOCAL_TABLES), the sidecars
    atomic    AtomicOutputs (a set of files renamed into place together), output-path checks,
              sidecar pairing
    saved     a SweepResult as npz, and its strict loader
    presets   user presets as JSON
    video     frames, MP4 and GIF writers, record_run
    phase     a phase diagram's table, sidecar, saved npz and spec codec
    bundles   the one writer of each set of files with its sidecar: write_run, write_sweep,
              write_phase, write_experiment (what vdr-tca and the app write alike)

Reading a preset loads no Numba (strict, codecs, presets). This package re-exports nothing:
import from the module that owns a name.
"""
