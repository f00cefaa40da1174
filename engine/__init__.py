"""VDR-TCA engine: the velocity dependent randomization traffic cellular automaton, headless."""

__version__ = "0.3.0"
