"""Pictures without Qt.

    palette   the colours of the uint8 encoding of a lattice (speeds, empty, bottlenecks)
    ring      the ring road as a circle (RingRaster), a frame's codes, palette, lines and text

This package re-exports nothing: import from the module that owns a name.
"""
