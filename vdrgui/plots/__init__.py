"""pyqtgraph drawing shared by the views and ``vdrgui figure``.

    style    configure, plain_axis, PALETTE, SYMBOLS, REGIME_BRUSHES, curve_pen, curve_item, scatter_item
    axes     TidyAxis, SpanAxis, SharedLegend, tidy_labels, settle_view, nice_ticks
    panels   Panel and the panels: Fundamental, Order, Cell, PhaseMap, Distribution, Section, TimeSpace
    figure   build_figure, figure_size, sweep_words, legend_entries, default_section, section_densities
"""
