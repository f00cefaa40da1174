"""The docks, one file each; a dock does not import another (``pyproject.toml``).

    form_dock    FormDock: base of the Sweep and Phase docks (fields, Start / Cancel, progress)
    parameters   ParameterDock: the live run's model and parameters
    sweep        SweepDock
    compute      Compute: the Sweep dock's Compute section (where sweeps and phase diagrams run)
    phase        PhaseDock
    detectors    DetectorDock
    readouts     ReadoutDock: live readouts and strip charts
    inspector    InspectorDock: the lattice strip, rule record, vehicle table
    ring         RingDock, RingView
"""
