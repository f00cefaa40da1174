"""VDR-TCA Explorer desktop application (PySide6 + pyqtgraph). Calls the engine for every number.

Its rooms, top to bottom (a room imports only the rooms below it; ``pyproject.toml`` keeps it so)::

    __main__, app   ``python -m vdrgui``: options, checks, dispatch (window | figure | phase-figure)
    notebook        ``figure(result)``: the app's figures as images in a notebook, without a window
    figures         ``vdrgui figure`` and ``vdrgui phase-figure``: an experiment drawn to files
    report          the clipped-widget report of a window (``--report``)
    window/         the main window: composes the docks and tabs and routes between them
    docks/          one file per dock (Parameters, Sweep and its Compute section, Phase, ...)
    views/          the central tabs (time-space, sweep results, phase diagram, local measurements)
    plots/          pyqtgraph drawing shared by the views and ``vdrgui figure``
    workers/        no widgets: every thread and process (live run, sweeps, detectors, video)
    widgets/        plain Qt pieces (forms, notes, tabs, the text-clipping checker)
    export          widget -> PNG/SVG bytes, the diagram as an image, the live view's files
"""
