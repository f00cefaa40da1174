"""Pictures without Qt.

    palette   the colours of the uint8 encoding of a lattice (speeds, empty, bottlenecks)

This package re-exports nothing: import from the module that owns a name.
"""
