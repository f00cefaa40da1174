"""The notebook API's keywords as the command line's options: each keyword of ``lab.sweep``,
``lab.run``, ``lab.phase`` ... is the option of the same schema field, its value turned into the
option's text, parsed by the command's own parser (engine.cli) and built into the engine's spec by
the command's own builder. So the notebook and ``vdr-tca`` give the same numbers by construction,
and every refusal is the command line's, named by the keyword instead of the option
(:func:`refusal`).

numpy-free at import, like engine.cli. Must not import Qt, pyqtgraph or vdrgui.
"""

from __future__ import annotations

import argparse
import difflib
import math
import numbers
import re
from collections.abc import Mapping

from engine.cli import COMMANDS
from engine.cli.options import COUNTS, PROG, Parser, UsageError, model_fields
from engine.schema import ParameterError, shown

#: Options a command takes that a notebook does not set by keyword: its output files (a result's
#: ``save`` writes them), the video.
_NOT_KEYWORDS = {
    "run": ("out", "history", "video", "video_kind", "video_fps", "video_every"),
    "sweep": ("out",),
    "histograms": ("out",),
    "phase": ("out", "save"),
}

#: Keywords whose option's field has another name (the phase diagram's axes).
_RENAMED = {"x_axis": "x", "y_axis": "y"}


class Options:
    """The keywords of one command (``run``, ``sweep``, ``histograms``, ``phase``): its parser
    (the command's, with no output required), and each keyword's option and action."""

    def __init__(self, command: str):
        self.command = command
        self.parser = Parser(prog=f"lab.{command}", allow_abbrev=False)
        COMMANDS[command].add_arguments(self.parser)
        self.actions: dict[str, argparse.Action] = {}
        for action in self.parser._actions:
            if not action.option_strings or action.dest in ("help", *_NOT_KEYWORDS[command]):
                action.required = False  # (--out: a result's save names it)
                continue
            self.actions[_RENAMED.get(action.dest, action.dest)] = action
        #: option -> keyword, to name refusals by the keyword
        self.keyword_of = {opt: kw for kw, a in self.actions.items() for opt in a.option_strings}
        #: the keywords a list of values makes a family of (as ``--family NAME=V1,V2``)
        self.model_parameters = {
            name for name, f in model_fields().items() if name not in COUNTS and f.type != "numbers"
        } | {"model", "alpha", "beta"}

    @property
    def keywords(self) -> tuple[str, ...]:
        return tuple(self.actions)

    def argv(self, keywords: Mapping) -> list[str]:
        """The options (``--name=text`` items) that ``keywords`` stand for; a list for a model's
        parameter (``p=[0.1, 0.5]``) is a family (``--family p=0.1,0.5``). ParameterError naming
        an unknown keyword and the close matches."""
        out: list[str] = []
        families: list[str] = []
        for name, value in keywords.items():
            if name not in self.actions:
                raise unknown_keyword(name, self.keywords, f"lab.{self.command}")
            if value is None:
                continue
            action = self.actions[name]
            option = action.option_strings[0]
            if name == "families":
                families += family_items(value)
            elif _is_list(value) and name in self.model_parameters and "families" in self.actions:
                families.append(f"{name}={option_text(value)}")
            elif action.nargs == 0:  # a flag: its option says True (or False: --no-distributions)
                if type(value).__name__ == "bool_":  # (numpy's)
                    value = bool(value)
                if not isinstance(value, bool):
                    raise ParameterError(name, f"must be True or False, got {shown(value)}")
                if value != action.default:
                    out.append(option)
            else:
                out.append(f"{option}={option_text(value)}")
        out += [f"--family={item}" for item in families]
        return out

    def parse(self, keywords: Mapping) -> tuple[argparse.Namespace, list[str]]:
        """The parsed options of ``keywords`` (as the command's ``args``) and the options themselves
        (the command line that gives the same numbers, without its outputs)."""
        argv = self.argv(keywords)
        with self.naming():
            return self.parser.parse_args(argv), argv

    def naming(self) -> _Naming:
        """A context in which a refusal of the command line (its UsageError, a ParameterError
        named by an option's field) becomes a ParameterError named by the keyword."""
        return _Naming(self)

    def refusal(self, exc: Exception) -> ParameterError:
        """``exc`` (a UsageError ``--option: reason`` or a ParameterError) as a ParameterError
        named by the keyword, its reason with every option named by its keyword."""
        if isinstance(exc, ParameterError):
            name, reason = self.keyword_name(exc.name), exc.reason
        else:
            text = str(exc)
            m = re.match(r"(--[A-Za-z0-9-]+|[A-Z]+): (.*)$", text, re.S)
            name, reason = (self.keyword_of.get(m[1], m[1].lstrip("-")), m[2]) if m else ("arguments", text)
        return ParameterError(name, self.keyword_text(reason))

    def keyword_name(self, name: str) -> str:
        """The keyword a refusal named ``name`` (a field's name or one it answers for) is about."""
        if name in self.actions:
            return name
        for kw, action in self.actions.items():
            if action.dest == name:
                return kw
        from engine.models import MODELS, groups

        for schema in (*groups().values(), *(m.fields for m in MODELS.values())):
            for f in schema:
                if name in f.errors and (_RENAMED.get(f.name, f.name) in self.actions):
                    return _RENAMED.get(f.name, f.name)
        return name

    def keyword_text(self, text: str) -> str:
        """``text`` with each option of this command named by its keyword (``--p0`` -> ``p0``)."""
        return re.sub(r"--[a-z][a-z0-9-]*", lambda m: self.keyword_of.get(m[0], m[0]), text)

    def command_line(self, argv: list[str]) -> list[str]:
        """The ``vdr-tca`` command line of these options (a sidecar's ``command``)."""
        return [PROG, self.command, *argv]


class _Naming:
    def __init__(self, options: Options):
        self.options = options

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is not None and issubclass(exc_type, UsageError | ParameterError):
            raise self.options.refusal(exc) from None
        return False


def unknown_keyword(name, known, where: str) -> ParameterError:
    """The refusal of a keyword that ``where`` does not take, naming the close matches."""
    close = difflib.get_close_matches(str(name), list(known), n=3, cutoff=0.6)
    hint = f"; did you mean {' or '.join(close)}?" if close else f"; it takes {', '.join(known)}"
    return ParameterError(str(name), f"not a keyword of {where}{hint}")


def _is_list(value) -> bool:
    if isinstance(value, str | bytes | Mapping):
        return False
    return isinstance(value, list | tuple | range) or type(value).__name__ == "ndarray"


def option_text(value) -> str:
    """A keyword's value as the text of its option: numbers as Python writes them back exactly
    (``repr`` of a float, never rounded), a list or array joined by commas, text as it is;
    anything else as ``str`` (refused, by name, by the option's check)."""
    if _is_list(value):
        return ",".join(option_text(v) for v in list(value))
    if isinstance(value, bool):
        return str(value)
    if isinstance(value, numbers.Integral):
        return str(int(value))
    if isinstance(value, numbers.Real):
        v = float(value)
        return repr(v) if math.isfinite(v) else str(v)
    return str(value)


def family_items(value) -> list[str]:
    """``families=`` as ``--family`` items: ``"p=0.1,0.5"``, a list of such texts, or a dict
    ``{"p": [0.1, 0.5], "vmax": [3, 5]}`` (their product is swept)."""
    if isinstance(value, Mapping):
        return [f"{name}={option_text(values)}" for name, values in value.items()]
    if _is_list(value):
        return [option_text(v) if not isinstance(v, str) else v for v in value]
    return [option_text(value)]
