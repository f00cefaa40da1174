"""The ensemble: 64 runs of the VDR-TCA (or of a zoo model it has the rule of) in the bits of one
machine word (issue 23).

    kernel   the bit-sliced Numba kernel: thermometer speed planes, the shared random words,
             the crossings behind the flow and M2, bit-sliced counts, each lane's joint
             (speed, gap) counts
    naive    its pure-Python twin, lane by lane (for the tests: bit for bit)
    words    a word of up to 64 runs: packing each lane's start, the noise levels, one run, each
             lane's Summary through the scalar runs' Tally

Importing this package loads nothing; kernel loads numba.
"""
