"""Every file in and out: strict reading, CSV tables and sidecars, atomic writing, saved sweeps,
presets, videos, and the writer of each set of files.

    tables    strict JSON/CSV reading, the codecs of parameters, measurement, sweeps and roads,
              every CSV table, the sidecars
    atomic    AtomicOutputs (a set of files renamed into place together), output-path checks,
              sidecar pairing
    saved     a SweepResult as npz, and its strict loader
    presets   user presets as JSON
    video     frames, MP4 and GIF writers, record_run
    bundles   the files of one figure, written together

This package re-exports nothing: import from the module that owns a name.
"""
