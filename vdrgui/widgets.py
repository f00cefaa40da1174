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


class ElidedLabel(QtWidgets.QLabel):
    """A one-line label that shows as much of its text as fits, ending in "…" (the whole text in
    its tooltip): a zoo model's description is longer than the status bar has room for."""

    def __init__(self, **kwargs):
        super().__init__("", **kwargs)
        self._full = ""
        self.setMinimumWidth(50)
        self.setSizePolicy(QtWidgets.QSizePolicy.Policy.Ignored, QtWidgets.QSizePolicy.Policy.Preferred)

    def set_full_text(self, text: str) -> None:
        self._full = text
        self._elide()

    def full_text(self) -> str:
        return self._full

    def _elide(self):
        width = self.contentsRect().width()
        self.setText(self.fontMetrics().elidedText(self._full, QtCore.Qt.TextElideMode.ElideRight, width))

    def resizeEvent(self, event):
        super().resizeEvent(event)
        self._elide()


class FittingTabs(QtWidgets.QTabWidget):
    """Tabs with a full and a short title: the short ones (the full one in the tooltip) when the
    full ones do not fit the width, so that no tab is hidden behind scroll arrows."""

    def __init__(self):
        super().__init__()
        self._titles: list[tuple[str, str]] = []
        self._short = False

    def add(self, page: QtWidgets.QWidget, title: str, short: str) -> None:
        self._titles.append((title, short))
        self.setTabToolTip(self.addTab(page, title), title)
        self._fit()

    def set_shown(self, page: QtWidgets.QWidget, shown: bool) -> None:
        """Show or hide the tab of ``page`` (a hidden tab's title takes no room)."""
        self.setTabVisible(self.indexOf(page), shown)
        self._fit()

    def _width_of(self, short: bool) -> int:
        bar, fm = self.tabBar(), self.tabBar().fontMetrics()
        pad = max(
            bar.tabSizeHint(i).width() - fm.horizontalAdvance(self.tabText(i)) for i in range(self.count())
        )
        return sum(
            fm.horizontalAdvance(t[short]) + pad for i, t in enumerate(self._titles) if self.isTabVisible(i)
        )

    def _fit(self):
        if not self._titles:
            return
        short = self._width_of(False) > self.width()
        if short != self._short or self.tabText(0) != self._titles[0][short]:
            self._short = short
            for i, titles in enumerate(self._titles):
                self.setTabText(i, titles[short])

    def resizeEvent(self, event):
        super().resizeEvent(event)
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
