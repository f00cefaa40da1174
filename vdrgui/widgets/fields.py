"""Named input fields with a reason label under each: the docks' forms.

A form is built from the engine's parameter schema (:class:`engine.schema.Field`:
:meth:`FieldForm.add_field`): the widget, its label, tooltip, default and choices all come from
the field. Values are read as text and validated by the engine; a
:class:`~engine.schema.ParameterError` names the parameter, and :meth:`FieldForm.show_error` puts
its reason under the field that answers for that name.

:class:`DockScrollArea` holds a dock's contents: it scrolls down, never across, and keeps the dock
at least as wide as what it holds; :func:`fit_text` sizes a field for the longest value it takes;
:class:`Dock` is the docks' base. :func:`guard_the_wheel` keeps the mouse wheel from changing
any drop-down, spin box or slider the user has not focused (the wheel scrolls the dock instead).
"""

from __future__ import annotations

import shiboken6
from PySide6 import QtCore, QtGui, QtWidgets

from engine.schema import Field, ParameterError, Schema

#: What a text field shows whole at the least: ten digits (or its default value, if longer).
SHORTEST_FIT = "0000000000"


def fit_text(edit: QtWidgets.QWidget, *samples: str) -> None:
    """Make ``edit`` at least wide enough to show each of ``samples`` whole (frame included)."""
    frame = edit.style().pixelMetric(QtWidgets.QStyle.PixelMetric.PM_DefaultFrameWidth, None, edit)
    m = edit.textMargins() if isinstance(edit, QtWidgets.QLineEdit) else QtCore.QMargins(2, 0, 2, 0)
    fm = edit.fontMetrics()
    # QLineEdit keeps 2 pixels inside its frame on each side; one more for rounding.
    width = max(fm.horizontalAdvance(s) for s in samples) + 2 * frame + m.left() + m.right() + 5
    edit.setMinimumWidth(width)


#: The inputs a mouse wheel would change: drop-downs, spin boxes and sliders (not scroll bars).
WHEEL_INPUTS = (QtWidgets.QComboBox, QtWidgets.QAbstractSpinBox, QtWidgets.QAbstractSlider)


def wheel_input(widget) -> bool:
    """Whether a wheel over ``widget`` would change a value (see :data:`WHEEL_INPUTS`)."""
    return isinstance(widget, WHEEL_INPUTS) and not isinstance(widget, QtWidgets.QScrollBar)


class _WheelGuard(QtCore.QObject):
    """The event filter of every wheel input (:func:`guard_the_wheel`)."""

    def eventFilter(self, obj, event):
        if event.type() == QtCore.QEvent.Type.Wheel and not obj.hasFocus():
            event.ignore()  # not for this input: Qt passes it on to its parent (the scroll area)
            return True
        return False


class _WheelGuardStyle(QtWidgets.QProxyStyle):
    """The application's style, unchanged, but every wheel input it polishes is guarded: once per
    widget as it is made, where an application-wide event filter ran Python for every event of
    the application (a third of the GUI tests' time, and every paint while the model runs)."""

    def __init__(self, base: str, guard: _WheelGuard):
        super().__init__(base)
        self._guard = guard

    def polish(self, arg):
        result = super().polish(arg)
        if isinstance(arg, QtWidgets.QWidget) and wheel_input(arg):
            if arg.focusPolicy() == QtCore.Qt.FocusPolicy.WheelFocus:
                # A wheel must not focus it either (the focus would let the next notch change it).
                arg.setFocusPolicy(QtCore.Qt.FocusPolicy.StrongFocus)
            arg.removeEventFilter(self._guard)  # (a widget polished again keeps one filter)
            arg.installEventFilter(self._guard)
        return result


def guard_the_wheel(app: QtWidgets.QApplication) -> None:
    """From now on, in the whole application, a mouse wheel changes a drop-down, spin box or
    slider only once the user has focused it (clicked it, or tabbed to it); over one that is not
    focused it scrolls what holds it (a dock's scroll area). Scrolling a dock past a drop-down
    changed its value, and the next sweep ran with it. Every such widget made later has it too
    (the application's style guards each one it polishes). Called by the main window; once is
    enough."""
    global _wheel_guard
    if isinstance(app.style(), _WheelGuardStyle) and shiboken6.isValid(_wheel_guard):
        return
    _wheel_guard = _WheelGuard(app)
    app.setStyle(_WheelGuardStyle(app.style().name(), _wheel_guard))


_wheel_guard: _WheelGuard | None = None


class WrappingField(QtWidgets.QPlainTextEdit):
    """A one-line value that wraps instead of scrolling, so a long list (densities, vehicle
    counts, families) is shown whole: as tall as its text, no scroll bars. It reads like a
    QLineEdit (``text``, ``setText``, ``editingFinished`` on Enter or leaving the field)."""

    editingFinished = QtCore.Signal()
    textEdited = QtCore.Signal(str)

    def __init__(self, text: str = ""):
        super().__init__()
        self.setTabChangesFocus(True)
        self.setLineWrapMode(QtWidgets.QPlainTextEdit.LineWrapMode.WidgetWidth)
        self.setWordWrapMode(QtGui.QTextOption.WrapMode.WrapAtWordBoundaryOrAnywhere)
        self.setHorizontalScrollBarPolicy(QtCore.Qt.ScrollBarPolicy.ScrollBarAlwaysOff)
        self.setVerticalScrollBarPolicy(QtCore.Qt.ScrollBarPolicy.ScrollBarAlwaysOff)
        self.setSizePolicy(QtWidgets.QSizePolicy.Policy.Expanding, QtWidgets.QSizePolicy.Policy.Fixed)
        self.document().setDocumentMargin(2)
        self.document().documentLayout().documentSizeChanged.connect(self._fit_height)
        self.setPlainText(text)
        self.textChanged.connect(self._typed)
        self._setting = False
        self._fit_height()

    def text(self) -> str:
        return self.toPlainText()

    def setText(self, text: str) -> None:
        self._setting = True
        try:
            self.setPlainText(text)
        finally:
            self._setting = False

    def setCursorPosition(self, position: int) -> None:
        cursor = self.textCursor()
        cursor.setPosition(min(position, len(self.toPlainText())))
        self.setTextCursor(cursor)

    def _typed(self):
        if not self._setting:
            self.textEdited.emit(self.toPlainText())

    def _fit_height(self, *_):
        lines = max(1, round(self.document().size().height()))  # in lines, for plain text
        margin = 2 * (self.frameWidth() + self.document().documentMargin())
        height = int(lines * self.fontMetrics().lineSpacing() + margin + 2)
        if height != self.height() or height != self.minimumHeight():
            self.setFixedHeight(height)

    def resizeEvent(self, event):
        super().resizeEvent(event)
        self._fit_height()

    def sizeHint(self):
        return QtCore.QSize(self.minimumWidth(), self.height())

    def keyPressEvent(self, event):
        if event.key() in (QtCore.Qt.Key.Key_Return, QtCore.Qt.Key.Key_Enter):
            self.editingFinished.emit()  # one value: Enter ends the edit, as in a line edit
            return
        super().keyPressEvent(event)

    def insertFromMimeData(self, source):
        self.insertPlainText(" ".join(source.text().split()))  # pasted lines become one value

    def focusOutEvent(self, event):
        super().focusOutEvent(event)
        self.editingFinished.emit()


def shown(widget: QtWidgets.QWidget) -> bool:
    """Whether ``widget`` is on screen: visible, and not in a dock whose tab is not the current
    one (Qt moves those out of the window and leaves them visible)."""
    if not widget.isVisible():
        return False
    window = widget.window()
    where = QtCore.QRect(widget.mapTo(window, QtCore.QPoint(0, 0)), widget.size())
    return window.rect().intersects(where)


class Dock(QtWidgets.QDockWidget):
    """A dock that notes its width before the main window's layout last changed it (the window
    keeps each dock's share of its width as it is resized: see ``MainWindow.resizeEvent``)."""

    #: (the window's width then, this dock's width before), from the first of this dock's
    #: resizes at that window width; None before the first.
    width_before_window: tuple[int, int] | None = None

    def resizeEvent(self, event):
        super().resizeEvent(event)
        window = self.window().width()
        if self.width_before_window is None or self.width_before_window[0] != window:
            self.width_before_window = (window, event.oldSize().width())


def dock_body(name: str, margin: int) -> tuple[QtWidgets.QWidget, QtWidgets.QVBoxLayout]:
    """The contents of a dock that stacks its parts in a column: a widget named ``name``, and its
    column (``margin`` pixels round it, 4 between parts). Filled, it goes into the dock in a
    :class:`DockScrollArea`."""
    body = QtWidgets.QWidget()
    body.setObjectName(name)
    lay = QtWidgets.QVBoxLayout(body)
    lay.setContentsMargins(margin, margin, margin, margin)
    lay.setSpacing(4)
    return body, lay


class DockScrollArea(QtWidgets.QScrollArea):
    """A dock's contents: scrolled vertically when the dock is short, never across.

    Its minimum width follows the contents' minimum width (and leaves room for the vertical
    scroll bar), so a dock cannot be made narrower than what it shows: nothing is cut at the
    right edge, and no focus change can scroll the contents sideways.
    """

    def __init__(self, body: QtWidgets.QWidget, parent=None):
        super().__init__(parent)
        self.setWidgetResizable(True)
        self.setHorizontalScrollBarPolicy(QtCore.Qt.ScrollBarPolicy.ScrollBarAlwaysOff)
        self.setWidget(body)
        body.installEventFilter(self)
        self._fit()

    def eventFilter(self, obj, event):
        if obj is self.widget() and event.type() == QtCore.QEvent.Type.LayoutRequest:
            self._fit()  # the contents' layout has changed (a row shown, a font changed)
        return super().eventFilter(obj, event)

    @staticmethod
    def steady_width(widget: QtWidgets.QWidget) -> int:
        """The width a widget across the whole of a dock's contents has with the vertical scroll
        bar shown, from the dock's width alone: what a layout that changes with the width (one
        column or two) must go by. Going by its own width, it could take two columns, be short
        enough to hide the bar, find itself wider, take one column, need the bar again, and so
        on without end."""
        area = widget.parentWidget()
        while area is not None and not isinstance(area, DockScrollArea):
            area = area.parentWidget()
        if area is None or area.widget() is None or area.widget().layout() is None:
            return widget.width()
        m = area.widget().layout().contentsMargins()
        bar = area.style().pixelMetric(QtWidgets.QStyle.PixelMetric.PM_ScrollBarExtent, None, area)
        return area.width() - 2 * area.frameWidth() - bar - m.left() - m.right()

    def _fit(self):
        body = self.widget()
        if body is None:
            return
        bar = self.style().pixelMetric(QtWidgets.QStyle.PixelMetric.PM_ScrollBarExtent, None, self)
        width = body.minimumSizeHint().width() + bar + 2 * self.frameWidth()
        if width != self.minimumWidth():
            self.setMinimumWidth(width)


def hold_wrapped_height(label: QtWidgets.QLabel, texts) -> None:
    """Fix a word-wrapped label's height at that of the tallest of ``texts`` at its steady width
    (:meth:`DockScrollArea.steady_width`). A label whose text changes while a run goes on (a
    step number, a vehicle's case) then never asks its dock to be laid out again, and is never
    caught by a paint with the height of its previous text. Call again when it is resized."""
    width = max(DockScrollArea.steady_width(label) - (label.width() - label.contentsRect().width()), 50)
    rect = QtCore.QRect(0, 0, width, 10_000)
    flags = int((QtCore.Qt.AlignmentFlag.AlignLeft | QtCore.Qt.TextFlag.TextWordWrap).value)
    fm = label.fontMetrics()
    needed = max(fm.boundingRect(rect, flags, text).height() for text in texts)
    needed += label.height() - label.contentsRect().height()
    if needed != label.height() or label.minimumHeight() != label.maximumHeight():
        label.setFixedHeight(needed)


class _FieldBox(QtWidgets.QWidget):
    """A field and its reason label. It asks the form for the spacing beside it on top of its
    least width (without insisting on it: QFormLayout forgets that spacing when it decides
    whether the field still fits beside its label), and for the least width of the form's widest
    field: every row of a form then fits beside its label or none does (one rule: rows with the
    label above beside rows with it to the left read as two layouts)."""

    def __init__(self, form: QtWidgets.QFormLayout, boxes: dict):
        super().__init__()
        self._form = form
        self._boxes = boxes  # the form's boxes by name (FieldForm.boxes)

    def own_width(self) -> int:
        return super().minimumSizeHint().width()

    def minimumSizeHint(self):
        hint = super().minimumSizeHint()
        widest = max((b.own_width() for b in self._boxes.values()), default=hint.width())
        return QtCore.QSize(max(widest, hint.width()) + max(self._form.horizontalSpacing(), 0), hint.height())


class FieldForm:
    """Fields in a QFormLayout. ``fields[name]`` is the input widget, ``errors[name]`` its label."""

    def __init__(self, form: QtWidgets.QFormLayout, field_prefix: str, error_prefix: str):
        self.form = form
        # A narrow dock puts a field that does not fit beside its label under it; every field
        # asks for the least width of the widest (_FieldBox), so all rows do so or none.
        form.setRowWrapPolicy(QtWidgets.QFormLayout.RowWrapPolicy.WrapLongRows)
        self.field_prefix, self.error_prefix = field_prefix, error_prefix
        self.fields: dict[str, QtWidgets.QWidget] = {}
        self.errors: dict[str, QtWidgets.QLabel] = {}
        self.labels: dict[str, QtWidgets.QLabel] = {}
        self.schema_fields: dict[str, Field] = {}  # the fields added with add_field
        self.boxes: dict[str, QtWidgets.QWidget] = {}  # each field's row: the widget and its reason
        #: The fields whose value the user typed (or chose) since the program last showed another
        #: value in them: only those are the user's, kept when the model changes (a preset's
        #: values are not) and kept by a family over models (see :meth:`typed_names`).
        self.typed: set[str] = set()
        self._label_widths: dict[str, int] = {}  # each label's own width
        #: Texts read in place of what some fields show (see :meth:`every_refusal`).
        self.standing_in: dict[str, str] = {}
        #: Called with a field's name when the user edits it (typing, a choice), if set.
        self.on_edit = None

    def _edited(self, name: str) -> None:
        """The user edited ``name`` (typed in it, or chose from it): it is the user's now."""
        self.typed.add(name)
        if self.on_edit is not None:
            self.on_edit(name)

    def add(
        self, name: str, label: str, widget: QtWidgets.QWidget, tip: str = "", row: int = -1
    ) -> QtWidgets.QWidget:
        widget.setObjectName(f"{self.field_prefix}{name}")
        widget.setToolTip(tip)
        err = QtWidgets.QLabel("")
        err.setObjectName(f"{self.error_prefix}{name}")
        err.setStyleSheet("color: #c00000;")
        err.setWordWrap(True)
        err.hide()
        box = _FieldBox(self.form, self.boxes)
        lay = QtWidgets.QVBoxLayout(box)
        lay.setContentsMargins(0, 0, 0, 0)
        lay.setSpacing(1)
        lay.addWidget(widget)
        lay.addWidget(err)
        caption = QtWidgets.QLabel(label)
        self.form.insertRow(row, caption, box)
        self.fields[name], self.errors[name], self.labels[name] = widget, err, caption
        self.typed.discard(name)
        # (activated and textEdited: the user's alone, never the program's setText / setCurrentIndex)
        edited = widget.activated if isinstance(widget, QtWidgets.QComboBox) else getattr(widget, "textEdited", None)
        if edited is not None:
            edited.connect(lambda *_a, n=name: self._edited(n))
        self.boxes[name] = box
        # QFormLayout (WrapLongRows) keeps a field beside its label while the width holds the
        # label and the field's least width; but it measures that row's label, not the widest
        # one the fields are placed after, and leaves out the spacing between the two: a field
        # would be squeezed by the difference. So every label is as wide as the widest, and
        # each field asks for that spacing more (see _FieldBox).
        self._label_widths[name] = caption.sizeHint().width()
        self._same_label_widths()
        return widget

    def _same_label_widths(self) -> None:
        widest = max(self._label_widths.values(), default=0)
        for c in self.labels.values():
            c.setMinimumWidth(widest)
        for box in self.boxes.values():  # (the widest field may have changed: see _FieldBox)
            box.updateGeometry()

    @staticmethod
    def tip_of(field: Field) -> str:
        """A schema field's tooltip: what it is, the values it takes and, for a field that
        applies to the running model, that it does so at once."""
        tip = field.tip
        if field.type in ("int", "number"):
            tip += f" ({field.range_text()})"
        if field.live:
            tip += "; applies at once"
        return tip

    def add_field(self, field: Field, row: int = -1) -> QtWidgets.QWidget:
        """The input for a schema field: a choice (or an on/off flag) as a combo box, a list or
        a specification as a field that wraps, anything else as a line; its tooltip is
        :meth:`tip_of`. ``row``: where in the form (-1: at the end)."""
        self.schema_fields[field.name] = field
        tip = self.tip_of(field)
        if field.type in ("choice", "flag"):
            return self.combo(field.name, field.label, field.choice_items, tip, row)
        fit = str(int(field.hi)) if field.type == "int" else ""
        line = self.line(
            field.name, field.label, field.text(field.default), tip, fit, wrap=field.type == "text", row=row
        )
        if field.empty_means and hasattr(line, "setPlaceholderText"):
            line.setPlaceholderText(field.empty_means)
        return line

    def set_fields(self, fields) -> list[str]:
        """Make the form's schema rows ``fields`` (engine.schema Fields, in order; they are the
        form's first rows, as every dock has them): a row another model's form lacks goes, a new
        one is made; a row both have keeps its widget (and what is connected to it) and takes
        the new field's label, tip and range. Its value stays if the user typed it (:attr:`typed`)
        and the new field takes it, else (shown by the program: a default, a preset's value; or
        not valid now) it becomes the new field's default. Returns the names of the new rows (to
        connect)."""
        wanted = {f.name: f for f in fields}
        for name in [n for n in self.schema_fields if n not in wanted]:
            self.form.takeRow(self.boxes[name])  # (removeRow deletes at once: PySide6 crashes)
            for widget in (self.labels[name], self.boxes[name]):
                widget.hide()
                widget.deleteLater()
            for table in (self.fields, self.errors, self.labels, self.schema_fields, self.boxes, self._label_widths):
                del table[name]
            self.typed.discard(name)
        kept = {}
        for name in self.schema_fields:
            taken = self.form.takeRow(self.boxes[name])
            kept[name] = (taken.labelItem.widget(), taken.fieldItem.widget())
        added = []
        for row, field in enumerate(fields):
            if field.name not in kept:
                self.add_field(field, row)
                added.append(field.name)
                continue
            caption, box = kept[field.name]
            self.form.insertRow(row, caption, box)
            old = self.schema_fields[field.name]
            if old != field:
                self._change_field(old, field)
        self._same_label_widths()
        return added

    def _change_field(self, old: Field, new: Field) -> None:
        """A kept row takes ``new`` in place of ``old`` (see :meth:`set_fields`)."""
        name = new.name
        widget = self.fields[name]
        value = self.value(name)
        typed = name in self.typed
        try:
            new.check(new.parse(value) if new.type not in ("choice", "flag") else value)
            valid = True
        except ParameterError:
            valid = False
        self.schema_fields[name] = new
        widget.setToolTip(self.tip_of(new))
        self.labels[name].setText(new.label)
        self._label_widths[name] = self.labels[name].sizeHint().width()
        if isinstance(widget, QtWidgets.QComboBox):
            if tuple(widget.itemData(i) or widget.itemText(i) for i in range(widget.count())) != new.choices:
                widget.blockSignals(True)
                widget.clear()
                for c in new.choice_items:
                    data, text = c if isinstance(c, tuple) else (None, c)
                    widget.addItem(text, data)
                widget.blockSignals(False)
        else:
            fit = str(int(new.hi)) if new.type == "int" else ""
            fit_text(widget, new.text(new.default), fit or SHORTEST_FIT, SHORTEST_FIT)
        if not typed or not valid:
            self.show(name, new.default)
        elif isinstance(widget, QtWidgets.QComboBox):
            self.set(name, value)
            self.typed.add(name)  # still the user's

    def typed_names(self, names) -> frozenset[str]:
        """Which of ``names`` hold a value the user typed (see :attr:`typed`)."""
        return frozenset(n for n in names if n in self.typed)

    def read(self, name: str):
        """The value of a schema field as the engine takes it (see :meth:`engine.schema.Field.parse`)."""
        field = self.schema_fields[name]
        if field.type == "flag":
            return self.value(name) == field.choices[0]
        return field.parse(self.value(name))

    def show(self, name: str, value) -> None:
        """Show the value of a schema field."""
        field = self.schema_fields[name]
        if field.type == "flag":
            value = field.choices[0 if value else 1]
        self.set(name, value if field.type in ("choice", "flag") else field.text(value))

    def show_refusal(self, error_name: str, reason: str, fallback: str) -> None:
        """Show a refusal under the field that answers for ``error_name`` (the one of that name,
        else the first whose ``errors`` list it), else under ``fallback``."""
        names = self.answering(error_name)
        self.show_error(names[0] if names else fallback, reason, fallback)

    def answering(self, error_name: str) -> tuple[str, ...]:
        """The names of the fields a refusal named ``error_name`` is about."""
        return tuple(f.name for f in Schema(self.schema_fields.values()).answering(error_name))

    def line(
        self,
        name: str,
        label: str,
        default: str,
        tip: str = "",
        fit: str = "",
        wrap: bool = False,
        row: int = -1,
    ) -> QtWidgets.QWidget:
        """A text field; ``fit``: the longest value it must show whole (beside its default and
        ten digits). A longer value scrolls inside the field, or with ``wrap`` (lists) the field
        grows a line (:class:`WrappingField`)."""
        edit = WrappingField(default) if wrap else QtWidgets.QLineEdit(default)
        fit_text(edit, default, fit or SHORTEST_FIT, SHORTEST_FIT)
        return self.add(name, label, edit, tip, row)

    def combo(self, name: str, label: str, choices, tip: str = "", row: int = -1) -> QtWidgets.QComboBox:
        """A choice; ``choices`` are texts, or (data, text) pairs whose data :meth:`value` gives."""
        box = QtWidgets.QComboBox()
        for c in choices:
            data, text = c if isinstance(c, tuple) else (None, c)
            box.addItem(text, data)
        return self.add(name, label, box, tip, row)

    def every_refusal(self, build, stand_in, fallback: str):
        """``build()``, and every field it refuses: after a refusal (a ParameterError) the fields
        that answer for it are read as ``stand_in(name)`` (a text they take) and it is built
        again, until no new field is refused. Returns (what it built or None, {field: reason})
        and shows each reason under its field (``fallback``: a refusal no field answers for).
        The engine names one field per refusal: without this, one bad field hid the others."""
        refused: dict[str, str] = {}
        built = None
        try:
            while True:
                try:
                    built = build()
                    break
                except ParameterError as exc:
                    names = self.answering(exc.name)
                    shown_under = names[0] if names else fallback
                    again = not names or any(n in refused or n in self.standing_in for n in names)
                    refused.setdefault(shown_under, exc.reason)
                    if again:  # no field to stand in for, or its stand-in refused too: stop
                        break
                    for n in names:
                        self.standing_in[n] = stand_in(n)
        finally:
            self.standing_in = {}
        self.clear_errors()
        for name, reason in refused.items():
            self.show_error(name, reason, fallback)
        return (None if refused else built), refused

    def value(self, name: str) -> str:
        if name in self.standing_in:
            return self.standing_in[name]
        w = self.fields[name]
        if isinstance(w, QtWidgets.QComboBox):
            return w.currentData() if w.currentData() is not None else w.currentText()
        return w.text().strip()

    def set(self, name: str, value) -> None:
        """Show ``value`` in a field (the program's doing: a value other than the one shown is
        no longer the user's, see :attr:`typed`)."""
        w = self.fields[name]
        before = self.value(name)
        if isinstance(w, QtWidgets.QComboBox):
            i = w.findData(value)
            w.setCurrentIndex(i) if i >= 0 else w.setCurrentText(str(value))
        else:
            w.setText("" if value is None else f"{value:g}" if isinstance(value, float) else str(value))
            w.setCursorPosition(0)  # a value longer than the field shows its beginning
        if self.value(name) != before:
            self.typed.discard(name)

    def row_visible(self, name: str, visible: bool) -> None:
        self.form.setRowVisible(self.fields[name].parentWidget(), visible)

    def has_errors(self) -> bool:
        return any(not err.isHidden() for err in self.errors.values())

    def clear_errors(self) -> None:
        for err in self.errors.values():
            err.hide()

    def show_error(self, name: str, reason: str, fallback: str) -> None:
        err = self.errors.get(name, self.errors[fallback])
        err.setText(reason)
        err.show()
