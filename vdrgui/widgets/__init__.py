"""Plain Qt pieces, with no knowledge of the window.

    fields     FieldForm, WrappingField, DockScrollArea, Dock, dock_body, guard_the_wheel
    notes      MessageBar (the status bar), WrappedNote
    tabs       FittingTabs, ElidedLabel
    clipping   text_problems, tick_texts: text that is cut, overlaps, or lies on the data
"""
