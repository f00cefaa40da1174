"""Exact answers for tiny systems (issue 24): a model's Markov chain enumerated from its rules.

    chain    every random outcome of a step of the model's pure-Python twin with its exact
             probability, the reachable states of a tiny ring, their stationary distribution, and
             the exact flow, speed distribution and stopped fraction; of a tiny open road
             (exact_road, exact_open) the exact current, density, profile, entry and exit rates
    exact    closed forms to check it against: DEHP's finite-L current of the random-sequential
             TASEP, the random-sequential, parallel and backward-ordered TASEPs' large-L phases

Importing this package loads nothing; chain loads numpy, exact only the standard library.
"""
