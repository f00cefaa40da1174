"""An example model plugin: the Nagel-Schreckenberg model with an acceleration of up to ``a`` cells
per step, the model between Nagel-Schreckenberg (a = 1) and an instantaneous acceleration
(a = vmax) of L. Wang, B.-H. Wang and B. Hu (Phys. Rev. E 63, 056117, 2001).

This module is what the entry point loads: the model's declaration only (no numpy, no Numba). The
rule is :mod:`vdr_tca_example_plugin.rule` (Numba, the kernel interface 1), its twin
:mod:`vdr_tca_example_plugin.twin` (pure Python).
"""

from engine.models.plugins import Law, PluginModel
from engine.schema import Field

MODEL = PluginModel(
    api=1,  # engine.kernels.layout.PLUGIN_API
    id="nasch-a",
    name="NaSch-a",
    title="Nagel-Schreckenberg with an acceleration of up to a cells per step",
    citation=(
        "L. Wang, B.-H. Wang and B. Hu, Cellular automaton traffic flow model between the Fukui-Ishibashi "
        "and Nagel-Schreckenberg models, Phys. Rev. E 63, 056117 (2001)"
    ),
    update=(
        "synchronous (parallel): every vehicle reads state t, R1 v = min(v + a, g, vmax), R2 with "
        "probability p one slower, R3 moves"
    ),
    own=(
        Field("p", "p (slowdown)", "probability", 0.1, live=True, option="--p", tip="slowdown probability of a moving vehicle"),
        Field(
            "accel",
            "a (acceleration)",
            "int",
            2,
            1,
            30,
            unit="cells/step\u00b2",
            option="--accel",
            tip="cells per step a vehicle may gain in one step (1: Nagel-Schreckenberg)",
        ),
    ),
    kernel="vdr_tca_example_plugin.rule:rule",
    twin="vdr_tca_example_plugin.twin:twin",
    cases=("the rule",),
    provenance=(
        "the rule as its title and abstract state it (a = 1 is the zoo's STCA bit for bit); the paper's "
        "delay rule for a > 1 not read"
    ),
    laws=(
        # Deterministic (p = 0): every jam dissolves, q = min(vmax k, 1 - k) (as for the NaSch).
        Law("q = min(vmax k, 1 - k) at p = 0", {"p": 0.0}, lambda cells, n, vmax: min(vmax * n, cells - n) / cells),
    ),
)
