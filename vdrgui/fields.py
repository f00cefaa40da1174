"""Named input fields with a reason label under each: the docks' forms.

Values are read as text and validated by the engine; a :class:`~engine.parameters.ParameterError`
names the parameter, and :meth:`FieldForm.show_error` puts its reason under that field.
"""

from __future__ import annotations

from PySide6 import QtWidgets


class FieldForm:
    """Fields in a QFormLayout. ``fields[name]`` is the input widget, ``errors[name]`` its label."""

    def __init__(self, form: QtWidgets.QFormLayout, field_prefix: str, error_prefix: str):
        self.form = form
        self.field_prefix, self.error_prefix = field_prefix, error_prefix
        self.fields: dict[str, QtWidgets.QWidget] = {}
        self.errors: dict[str, QtWidgets.QLabel] = {}

    def add(self, name: str, label: str, widget: QtWidgets.QWidget, tip: str = "") -> QtWidgets.QWidget:
        widget.setObjectName(f"{self.field_prefix}{name}")
        widget.setToolTip(tip)
        err = QtWidgets.QLabel("")
        err.setObjectName(f"{self.error_prefix}{name}")
        err.setStyleSheet("color: #c00000;")
        err.setWordWrap(True)
        err.hide()
        box = QtWidgets.QWidget()
        lay = QtWidgets.QVBoxLayout(box)
        lay.setContentsMargins(0, 0, 0, 0)
        lay.setSpacing(1)
        lay.addWidget(widget)
        lay.addWidget(err)
        self.form.addRow(label, box)
        self.fields[name], self.errors[name] = widget, err
        return widget

    def line(self, name: str, label: str, default: str, tip: str = "") -> QtWidgets.QLineEdit:
        return self.add(name, label, QtWidgets.QLineEdit(default), tip)

    def combo(self, name: str, label: str, choices, tip: str = "") -> QtWidgets.QComboBox:
        """A choice; ``choices`` are texts, or (data, text) pairs whose data :meth:`value` gives."""
        box = QtWidgets.QComboBox()
        for c in choices:
            data, text = c if isinstance(c, tuple) else (None, c)
            box.addItem(text, data)
        return self.add(name, label, box, tip)

    def value(self, name: str) -> str:
        w = self.fields[name]
        if isinstance(w, QtWidgets.QComboBox):
            return w.currentData() if w.currentData() is not None else w.currentText()
        return w.text().strip()

    def set(self, name: str, value) -> None:
        w = self.fields[name]
        if isinstance(w, QtWidgets.QComboBox):
            i = w.findData(value)
            w.setCurrentIndex(i) if i >= 0 else w.setCurrentText(str(value))
        else:
            w.setText("" if value is None else f"{value:g}" if isinstance(value, float) else str(value))

    def row_visible(self, name: str, visible: bool) -> None:
        self.form.setRowVisible(self.fields[name].parentWidget(), visible)

    def clear_errors(self) -> None:
        for err in self.errors.values():
            err.hide()

    def show_error(self, name: str, reason: str, fallback: str) -> None:
        err = self.errors.get(name, self.errors[fallback])
        err.setText(reason)
        err.show()
