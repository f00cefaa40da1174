"""The central tabs; each draws what it is given; a view does not import another (``pyproject.toml``).

    timespace   TimeSpaceView, SpeedLegend: the live time-space diagram
    results     ResultsView: a sweep's result tabs
    phase       PhaseView: the phase-diagram tab
    local       LocalView: the Local measurements tab
"""
