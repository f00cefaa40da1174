"""Every thread and process of the app, and no widget.

    jobs        Job, JobFailed: the one worker contract (six signals)
    live        LiveWorker, LiveController, LiveConfig, ZooWarmUp: the live simulation
    buffer      LiveBuffer, Frame, Pacer: what the live worker produced, for the views
    sweeps      SweepController, SweepJob, WorkerProcesses, CheckJob: sweeps and phase diagrams
    detectors   DetectorController, DetectorReadings: the live detectors and their readings
    video       VideoJob: a video of the live run
"""
