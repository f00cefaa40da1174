"""Tabs that shorten their titles to fit (:class:`FittingTabs`) and a label that elides
(:class:`ElidedLabel`).
"""

from __future__ import annotations

from PySide6 import QtCore, QtWidgets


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
