"""Plain widgets the window is made of, with no knowledge of the engine or the window: the status
bar that never cuts a message (:class:`MessageBar`), a label that elides (:class:`ElidedLabel`),
tabs that shorten their titles to fit (:class:`FittingTabs`), a note that wraps at its full height
(:class:`WrappedNote`)."""

from __future__ import annotations

from PySide6 import QtCore, QtWidgets


class MessageBar(QtWidgets.QStatusBar):
    """The window's status bar, through which every message goes (``showMessage``, from the
    program or a menu's status tip): a message longer than the bar has room for beside its
    permanent readouts is never cut; it ends in "…" and is whole in the bar's tooltip (and in
    :meth:`full_message`) while it is shown, and is elided again when the window is resized."""

    def __init__(self, parent=None):
        super().__init__(parent)
        self._full = ""
        self._shown = ""  # the text this bar last gave QStatusBar (the full one, or elided)
        self._permanent: list[QtWidgets.QWidget] = []
        self._timer = QtCore.QTimer(self, singleShot=True)  # a timed message's end (kept across re-elisions)
        self._timer.timeout.connect(self.clearMessage)
        self.messageChanged.connect(self._changed)

    def full_message(self) -> str:
        """The message shown now, whole ("" if none)."""
        return self._full if self.currentMessage() else ""

    def message_room(self) -> int:
        """The width a message has: left of the permanent readouts (QStatusBar draws it from
        6 pixels in, and keeps as much on its right)."""
        lefts = [w.x() for w in self._permanent if w.isVisible()]
        return max(min(lefts, default=self.width()) - 12, 20)

    def addPermanentWidget(self, widget, stretch=0):
        self._permanent.append(widget)
        super().addPermanentWidget(widget, stretch)

    def showMessage(self, text: str, timeout: int = 0) -> None:
        self._full = " ".join(text.split())  # one line: a second would be drawn over the first
        self._timer.stop()
        if timeout > 0:
            self._timer.start(timeout)
        self._fit()

    def _fit(self) -> None:
        shown = self.fontMetrics().elidedText(self._full, QtCore.Qt.TextElideMode.ElideRight, self.message_room())
        self.setToolTip(self._full if shown != self._full else "")
        self._shown = shown
        super().showMessage(shown)

    def _changed(self, text: str) -> None:
        if not text:
            self._full = self._shown = ""
            self.setToolTip("")
            self._timer.stop()
        elif text != self._shown:  # shown by Qt itself (a menu's status tip): made to fit too
            self._full = " ".join(text.split())
            self._timer.stop()
            self._fit()

    def resizeEvent(self, event):
        super().resizeEvent(event)
        # The room changed: elide the whole text again, once the readouts are laid out.
        QtCore.QTimer.singleShot(0, self, self._refit)

    def _refit(self):
        if self._full and self.currentMessage():
            self._fit()


class WrappedNote(QtWidgets.QLabel):
    """A word-wrapped note in a form's field column, as tall as its text at its width (a dock's
    scroll area lays its contents out by their least size, not by height for width: a plain
    wrapped label there was squeezed to fewer lines than its text takes)."""

    def __init__(self, text: str = "", **kwargs):
        super().__init__(text, **kwargs)
        self.setWordWrap(True)

    def setText(self, text: str) -> None:
        super().setText(text)
        self._hold()

    def resizeEvent(self, event):
        super().resizeEvent(event)
        self._hold()

    def _hold(self):
        needed = self.heightForWidth(self.width()) if self.text() else 0
        if needed > 0 and needed != self.minimumHeight():
            self.setMinimumHeight(needed)


def empty_or_content(owner: QtWidgets.QWidget, text: str, empty_name: str, content_name: str):
    """A result tab's two states, in a new vertical layout of ``owner``: a centred message that
    says what the tab needs (shown until there is a result: no empty axes) and its content
    (hidden until then). Returns (the layout, the message, the content, the content's layout)."""
    lay = QtWidgets.QVBoxLayout(owner)
    lay.setContentsMargins(2, 2, 2, 2)
    empty = QtWidgets.QLabel(text, objectName=empty_name)
    empty.setWordWrap(True)
    empty.setAlignment(QtCore.Qt.AlignmentFlag.AlignCenter)
    empty.setContentsMargins(24, 24, 24, 24)
    lay.addWidget(empty, 1)
    content = QtWidgets.QWidget(objectName=content_name)
    content.hide()
    lay.addWidget(content, 1)
    inner = QtWidgets.QVBoxLayout(content)
    inner.setContentsMargins(0, 0, 0, 0)
    return lay, empty, content, inner
