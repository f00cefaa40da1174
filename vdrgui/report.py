"""What a person would see wrong in a window: text cut by its widget, widgets cut by their
container, a window larger than its screen. Used by ``vdrgui --report`` and the display tests.

Every check compares font metrics with geometry, so it holds on any platform, but only a real
display (xcb) lays docks and toolbars out as a user's desktop does. No engine code here.
"""

from __future__ import annotations

import re

from PySide6 import QtCore, QtGui, QtWidgets

#: Pixels of slack allowed before a text counts as cut (anti-aliasing, rounding of advances).
SLACK = 1


def rect_dict(r: QtCore.QRect) -> dict:
    return {"x": r.x(), "y": r.y(), "width": r.width(), "height": r.height()}


def _plain(text: str) -> str:
    """Label text as drawn: rich text without its tags and entities, mnemonics without '&'."""
    if "<" in text:
        doc = QtGui.QTextDocument()
        doc.setHtml(text)
        return doc.toPlainText()
    return text.replace("&&", "\0").replace("&", "").replace("\0", "&")


def _advance(fm: QtGui.QFontMetrics, text: str) -> int:
    return max((fm.horizontalAdvance(line) for line in text.splitlines()), default=0)


def _entry(w: QtWidgets.QWidget, text: str, needed: int, available: int, what: str = "") -> dict:
    return {
        "objectName": w.objectName() or _path(w),
        "class": type(w).__name__,
        "text": text,
        "needed": int(needed),
        "available": int(available),
        "what": what or "text",
    }


def _path(w: QtWidgets.QObject) -> str:
    """objectName of the nearest named ancestor, for widgets without a name of their own."""
    names = []
    while w is not None and len(names) < 4:
        names.append(w.objectName() or type(w).__name__)
        if w.objectName():
            break
        w = w.parent()
    return "/".join(reversed(names))


def _label(w: QtWidgets.QLabel) -> list[dict]:
    text = _plain(w.text())
    if not text.strip() or w.pixmap() is not None and not w.pixmap().isNull():
        return []
    cr = w.contentsRect()
    margin = 2 * w.margin() + max(w.indent(), 0)
    if w.wordWrap():
        needed = w.heightForWidth(w.width())
        if needed > w.height() + SLACK:
            return [_entry(w, text, needed, w.height(), "wrapped height")]
        return []
    needed = _advance(w.fontMetrics(), text) + margin
    return [_entry(w, text, needed, cr.width())] if needed > cr.width() + SLACK else []


def _button(w: QtWidgets.QAbstractButton) -> list[dict]:
    text = _plain(w.text())
    if not text.strip():
        return []
    style, fm = w.style(), w.fontMetrics()
    needed = _advance(fm, text)
    if not w.icon().isNull():
        needed += w.iconSize().width() + 4
    if isinstance(w, QtWidgets.QCheckBox | QtWidgets.QRadioButton):
        indicator = QtWidgets.QStyle.PixelMetric.PM_IndicatorWidth
        spacing = QtWidgets.QStyle.PixelMetric.PM_CheckBoxLabelSpacing
        needed += style.pixelMetric(indicator, None, w) + style.pixelMetric(spacing, None, w)
    elif isinstance(w, QtWidgets.QPushButton):
        needed += 2 * style.pixelMetric(QtWidgets.QStyle.PixelMetric.PM_ButtonMargin, None, w)
    else:  # tool buttons: a small frame
        needed += 4
        if isinstance(w, QtWidgets.QToolButton) and w.menu() is not None:
            needed += style.pixelMetric(QtWidgets.QStyle.PixelMetric.PM_MenuButtonIndicator, None, w)
    return [_entry(w, text, needed, w.width())] if needed > w.width() + SLACK else []


def _combo(w: QtWidgets.QComboBox) -> list[dict]:
    """The text shown cut, and any other choice that would be when chosen (a choice the list
    shows whole is cut in the box once picked: "Capacity drop [veh/ste")."""
    if not w.count():
        return []
    opt = QtWidgets.QStyleOptionComboBox()
    w.initStyleOption(opt)
    field = w.style().subControlRect(
        QtWidgets.QStyle.ComplexControl.CC_ComboBox, opt, QtWidgets.QStyle.SubControl.SC_ComboBoxEditField, w
    )
    out = []
    model = w.model()
    for i in range(w.count()):
        item = model.item(i) if isinstance(model, QtGui.QStandardItemModel) else None
        if item is not None and not item.isEnabled():
            continue  # cannot be chosen
        text = w.itemText(i)
        needed = _advance(w.fontMetrics(), text) + 2
        if text and needed > field.width() + SLACK:
            what = "text" if i == w.currentIndex() else "choice cut when chosen"
            out.append(_entry(w, text, needed, field.width(), what))
    return out


def _table(w: QtWidgets.QTableView) -> list[dict]:
    """Cells of a table whose text the column cuts ("59..."), in the rows in view."""
    model = w.model()
    if model is None:
        return []
    out = []
    header, rows = w.horizontalHeader(), w.verticalHeader()
    fm = w.fontMetrics()
    margin = 2 * (w.style().pixelMetric(QtWidgets.QStyle.PixelMetric.PM_FocusFrameHMargin, None, w) + 1)
    first = max(rows.visualIndexAt(0), 0)
    last = rows.visualIndexAt(w.viewport().height() - 1)
    last = model.rowCount() - 1 if last < 0 else last
    for col in range(model.columnCount()):
        if header.isSectionHidden(col):
            continue
        width = header.sectionSize(col)
        for row in range(first, last + 1):
            text = model.data(model.index(row, col), QtCore.Qt.ItemDataRole.DisplayRole)
            text = "" if text is None else str(text)
            needed = _advance(fm, text) + margin
            if text and needed > width + SLACK:
                out.append(_entry(w, text, needed, width, "table cell"))
                break  # one per column
    return out


def _line_edit(w: QtWidgets.QLineEdit) -> list[dict]:
    text = w.text() if w.echoMode() == QtWidgets.QLineEdit.EchoMode.Normal else ""
    if not text:
        return []
    m = w.textMargins()
    # QLineEdit keeps a 2-pixel margin inside its frame (QLineEditPrivate::horizontalMargin).
    frame = w.style().pixelMetric(QtWidgets.QStyle.PixelMetric.PM_DefaultFrameWidth, None, w)
    available = w.width() - 2 * frame - m.left() - m.right() - 4
    parent = w.parentWidget()
    if isinstance(parent, QtWidgets.QAbstractSpinBox):
        available = w.width() - m.left() - m.right() - 4
    needed = _advance(w.fontMetrics(), text)
    owner = parent if isinstance(parent, QtWidgets.QAbstractSpinBox) else w
    return [_entry(owner, text, needed, available)] if needed > available + SLACK else []


def _tab_bar(w: QtWidgets.QTabBar) -> list[dict]:
    out = []
    bar = w.rect()
    # Scroll buttons (shown when the tabs do not fit) cover the bar's right end.
    buttons = [b for b in w.findChildren(QtWidgets.QToolButton) if b.isVisible()]
    if buttons:
        bar.setRight(min(b.geometry().left() for b in buttons) - 1)
    for i in range(w.count()):
        if not w.isTabVisible(i):  # a hidden tab takes no room
            continue
        r = w.tabRect(i)
        hint = w.tabSizeHint(i)
        text = _plain(w.tabText(i))
        if r.width() + SLACK < hint.width() and w.elideMode() != QtCore.Qt.TextElideMode.ElideNone:
            out.append(_entry(w, text, hint.width(), r.width(), "tab elided"))
        elif not bar.contains(r):
            visible = r.intersected(bar).width()
            out.append(_entry(w, text, r.width(), max(visible, 0), "tab outside the bar"))
    return out


def _header(w: QtWidgets.QHeaderView) -> list[dict]:
    out = []
    model = w.model()
    if model is None:
        return out
    fm = w.fontMetrics()
    margin = 2 * w.style().pixelMetric(QtWidgets.QStyle.PixelMetric.PM_HeaderMargin, None, w)
    indicator = 0
    if w.isSortIndicatorShown():
        indicator = w.style().pixelMetric(QtWidgets.QStyle.PixelMetric.PM_HeaderMarkSize, None, w) + margin
    view = w.viewport().rect() if w.orientation() == QtCore.Qt.Orientation.Horizontal else None
    for i in range(w.count()):
        if w.isSectionHidden(i):
            continue
        text = str(model.headerData(i, w.orientation(), QtCore.Qt.ItemDataRole.DisplayRole) or "")
        if not text or w.orientation() != QtCore.Qt.Orientation.Horizontal:
            continue
        size = w.sectionSize(i)
        needed = _advance(fm, text) + margin + (indicator if w.sortIndicatorSection() == i else 0)
        if needed > size + SLACK:
            out.append(_entry(w, text, needed, size, "header section"))
        x = w.sectionViewportPosition(i)
        if view is not None and (x < 0 or x + size > view.width() + SLACK):
            seen = max(0, min(x + size, view.width()) - max(x, 0))
            out.append(_entry(w, text, size, seen, "header section outside the view"))
    return out


def _dock_title(w: QtWidgets.QDockWidget) -> list[dict]:
    if w.isFloating() or w.titleBarWidget() is not None:
        return []
    text = w.windowTitle()
    buttons = 2 * (w.style().pixelMetric(QtWidgets.QStyle.PixelMetric.PM_TitleBarButtonSize, None, w) + 4)
    needed = _advance(w.fontMetrics(), text) + buttons + 8
    return [_entry(w, text, needed, w.width(), "dock title")] if needed > w.width() + SLACK else []


def _cut_across(w: QtWidgets.QWidget) -> bool:
    region = w.visibleRegion()
    return not region.isEmpty() and region.boundingRect().width() + SLACK < w.width()


def _cut_by_container(w: QtWidgets.QWidget) -> list[dict]:
    """A visible widget of which only part shows across: its container is too narrow for it
    (a form half scrolled out of a dock's view across counts too; vertical scrolling is how a
    long form is read). Only the outermost such widget is reported, not each of its children."""
    parent = w.parentWidget()
    if not _cut_across(w) or (parent is not None and _cut_across(parent)):
        return []
    seen = w.visibleRegion().boundingRect().width()
    return [_entry(w, _text_of(w), w.width(), seen, "widget cut across")]


def _scroll_bar(w: QtWidgets.QScrollArea) -> list[dict]:
    bar = w.horizontalScrollBar()
    if not bar.isVisible():
        return []
    inner = w.widget()
    needed = inner.minimumSizeHint().width() if inner is not None else bar.maximum() + w.width()
    return [_entry(w, "", needed, w.viewport().width(), "horizontal scroll bar")]


def _status_bar(w: QtWidgets.QStatusBar) -> list[dict]:
    """The status bar's message: cut if wider than its room (left of the permanent readouts,
    ``message_room`` where the bar says it; else its width less QStatusBar's margins), or
    shortened ("…") with the whole text nowhere (its tooltip)."""
    text = w.currentMessage()
    if not text:
        return []
    room = w.message_room() if callable(getattr(w, "message_room", None)) else w.width() - 12
    needed = _advance(w.fontMetrics(), text)
    if needed > room + SLACK:
        return [_entry(w, text, needed, room, "status message cut")]
    if text.endswith("…") and len(w.toolTip()) <= len(text):
        return [_entry(w, text, needed, room, "status message shortened, whole nowhere")]
    return []


def _text_of(w: QtWidgets.QWidget) -> str:
    for attr in ("text", "currentText", "windowTitle"):
        fn = getattr(w, attr, None)
        if callable(fn):
            try:
                value = fn()
            except TypeError:
                continue
            if isinstance(value, str) and value:
                return _plain(value)
    return ""


_CHECKS = (
    (QtWidgets.QLabel, _label),
    (QtWidgets.QAbstractButton, _button),
    (QtWidgets.QComboBox, _combo),
    (QtWidgets.QLineEdit, _line_edit),
    (QtWidgets.QTabBar, _tab_bar),
    (QtWidgets.QHeaderView, _header),
    (QtWidgets.QTableView, _table),
    (QtWidgets.QDockWidget, _dock_title),
    (QtWidgets.QScrollArea, _scroll_bar),
    (QtWidgets.QStatusBar, _status_bar),
)

_INTERNAL = re.compile(r"^qt_")


def _shown(w: QtWidgets.QWidget) -> bool:
    """Visible on screen at least in part (a scroll area shows itself through its viewport)."""
    if not w.isVisible():
        return False
    parts = [w]
    if isinstance(w, QtWidgets.QAbstractScrollArea):  # shown through its viewport and contents
        parts += [w.viewport(), *w.viewport().findChildren(QtWidgets.QWidget)]
    return any(not p.visibleRegion().isEmpty() for p in parts)


def clipped_widgets(window: QtWidgets.QWidget) -> list[dict]:
    """Every visible widget of ``window`` whose text does not fit it, or that its container cuts.

    Returns a list of ``{objectName, class, text, needed, available, what}`` (pixels).
    """
    out: list[dict] = []
    for w in [window, *window.findChildren(QtWidgets.QWidget)]:
        if not _shown(w):
            continue
        for cls, check in _CHECKS:
            if isinstance(w, cls):
                out.extend(check(w))
                break
        # Qt's own parts (qt_scrollarea_viewport, …) are cut by design; their text is not.
        internal = _INTERNAL.match(w.objectName() or "")
        if w is not window and not internal and not isinstance(w, QtWidgets.QMenu):
            out.extend(_cut_by_container(w))
        for fn in getattr(w, "report_clipped", None), getattr(w, "clipped_labels", None):
            if callable(fn):  # views that draw their own text (plots) check it themselves
                out.extend(fn())
    screen = window.screen().availableGeometry()
    frame = window.frameGeometry()
    if not screen.contains(frame):
        out.append(
            {
                "objectName": window.objectName(),
                "class": type(window).__name__,
                "text": window.windowTitle(),
                "needed": frame.width() if frame.width() > screen.width() else frame.height(),
                "available": screen.width() if frame.width() > screen.width() else screen.height(),
                "what": "window larger than the screen's available area",
            }
        )
    return out


def window_report(window: QtWidgets.QWidget) -> dict:
    """Screen and window geometry, the window icon's sizes (none: no icon) and every clipped
    widget, as ``vdrgui --report`` writes them."""
    screen = window.screen()
    return {
        "platform": QtGui.QGuiApplication.platformName(),
        "screen": rect_dict(screen.geometry()),
        "available": rect_dict(screen.availableGeometry()),
        "window": rect_dict(window.frameGeometry()),
        "icon": sorted([s.width(), s.height()] for s in window.windowIcon().availableSizes()),
        "clipped": clipped_widgets(window),
    }
