"""``vdr-tca experiment``: the data of one of the paper's figures (or ``--all``), each figure's
files in the ``--out`` folder (engine.files.bundles.write_experiment)."""

from __future__ import annotations

import argparse

from engine.cli.options import (
    Progress,
    add_experiment_options,
    backend_options,
    experiment_names,
    list_experiments,
    make_backend,
    prepare_experiments,
    stop_if_interrupted,
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_experiment_options(p, backends=True)


def run(args, argv) -> None:
    from engine import experiments
    from engine.files.bundles import write_experiment

    if args.list:
        list_experiments()
        return
    names = experiment_names(args)
    chosen = backend_options(args)
    exps, outdir = prepare_experiments(names, args.scale, args.out, kernel=args.kernel)
    with make_backend(chosen) as backend:
        for exp in exps:
            bar = Progress(exp.name)
            try:
                res = experiments.compute(exp, backend=backend, progress=bar)
            finally:
                bar.close()
            stop_if_interrupted()
            write_experiment(res, outdir, argv, backend.threads, backend=backend.describe())
            print(f"{exp.name}: {outdir / exp.name}.*")
