"""Progress of the notebook API's runs: a tqdm bar (``tqdm.auto``: a widget in a notebook, text in
a terminal) when the session is interactive, nothing otherwise. tqdm is imported only when a bar
is shown. tqdm's own ``TQDM_DISABLE=1`` turns every bar off (the documentation's build sets it for
its notebooks' kernels).

Must not import Qt, pyqtgraph or vdrgui.
"""

from __future__ import annotations

import sys

from engine.schema import ParameterError, shown


def interactive() -> bool:
    """Whether a person watches: an IPython kernel (a notebook) or a terminal on stderr."""
    shell = sys.modules.get("IPython")
    if shell is not None:
        try:
            ip = shell.get_ipython()
        except Exception:  # (an IPython without a shell)
            ip = None
        if ip is not None and getattr(ip, "kernel", None) is not None:
            return True
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):  # (a closed or replaced stderr)
        return False


def wanted(progress) -> bool:
    """``progress`` (None: when :func:`interactive`; True: always; False: never) as a decision;
    ParameterError naming ``progress`` for anything else."""
    if progress is None:
        return interactive()
    if not isinstance(progress, bool):
        raise ParameterError("progress", f"must be True, False or None (when interactive), got {shown(progress)}")
    return progress


def _bar_class():
    """tqdm's bar: ``tqdm.auto``'s (a widget in a notebook) where ipywidgets is there, else the
    text bar (``tqdm.auto`` would warn, then fall back to it)."""
    try:
        from tqdm.std import tqdm
    except ImportError:
        raise ImportError("progress needs tqdm: pip install 'vdr-tca-explorer[notebook]' (or progress=False)") from None
    try:
        import ipywidgets  # noqa: F401
        from tqdm.auto import tqdm
    except ImportError:
        pass
    return tqdm


class Bar:
    """The ``progress(done, total)`` callback of a run or sweep: a tqdm bar labelled ``label`` if
    :func:`wanted`, else nothing. Close it (or use it as a context manager) when the work ends."""

    def __init__(self, label: str, progress=None):
        self.label = label
        self.enabled = wanted(progress)
        self._bar = None

    def __call__(self, done: int, total: int) -> None:
        if not self.enabled or total <= 0:
            return
        if self._bar is None:
            self._bar = _bar_class()(total=total, desc=self.label, leave=False)
        self._bar.total = total
        self._bar.n = done
        self._bar.refresh()

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False
