"""VDR-TCA Explorer desktop application (PySide6 + pyqtgraph). Calls the engine for every number."""
