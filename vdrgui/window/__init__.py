"""The main window: composes the docks and tabs and routes between them; holds no domain state.

    mainwindow   MainWindow, DEFAULT_RUN
    menus        ACTIONS, MENUS, TOOLBAR, the Presets and Help menus
    layout       WindowLayout (geometry and dock shares in QSettings), arrange_docks, open_settings
    frames       Frames: the display timer and redraw schedule; the selected vehicle
    files        Files: the live view's exports, the video and its progress, a result view's exports
    opening      Opening: open a saved sweep or phase diagram, load and save presets
    dialogs      the file dialogs in the remembered folder, the questions, VideoOptions, written
"""
