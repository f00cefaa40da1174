"""Broken model plugins, one way each (the explorer must skip them by name, with the reason)."""

from dataclasses import replace

from engine.models.plugins import PluginModel
from engine.schema import Field

_GOOD = PluginModel(
    api=1,
    id="broken-ok",
    name="broken",
    title="a model that would be fine",
    citation="nowhere",
    update="parallel",
    own=(Field("p", "p", "probability", 0.1, option="--p"),),
    kernel="vdr_tca_broken_plugin.rules:rule",
    twin="vdr_tca_broken_plugin.rules:twin",
)

#: Written for an interface this version does not have.
OLD_API = replace(_GOOD, api=0, id="broken-old-api")
#: The id of a model of the zoo.
CLASH = replace(_GOOD, id="stca")
#: Not a declaration at all.
NOT_A_MODEL = {"id": "broken-dict"}
#: A parameter whose default is outside its own range.
BAD_SCHEMA = replace(_GOOD, id="broken-schema", own=(Field("q", "q", "probability", 1.5, option="--q"),))
