"""Exact answers for tiny systems (issue 24): a model's Markov chain enumerated from its rules.

    chain    every random outcome of a step of the model's pure-Python twin with its exact
             probability, the reachable states of a tiny ring, their stationary distribution, and
             the exact flow, speed distribution and stopped fraction

Importing this package loads nothing; chain loads numpy.
"""
