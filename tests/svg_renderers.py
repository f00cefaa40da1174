"""SVG renderers for the tests (librsvg's ``rsvg-convert``, QtSvg's QSvgRenderer, headless
Chromium) and a comparison of a rasterized SVG with the PNG of the same view.

A renderer that is missing fails the test that needs it, with the command that installs it
(``scripts/setup.sh --test`` installs them all), as a missing Xvfb does in test_display.

:func:`compare` looks at what a reader sees, per kind of ink: the dark pixels (axes, ticks,
text, black marks) and the pixels of each saturated hue (the curves, the colour maps). For each
kind, the share of the PNG's pixels that have a pixel of the same kind in the SVG's raster within
``tolerance`` pixels (nothing missing or moved) and the share of the raster's pixels that have one
in the PNG (nothing added: no blob, no axis off the data).
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pytest

#: Each renderer: its program (None: in-process) and how to install it.
RENDERERS = {
    "qtsvg": (None, "QtSvg comes with PySide6 (pip install -e .)"),
    "rsvg": ("rsvg-convert", "./test.sh installs it (scripts/setup.sh --test; Debian package librsvg2-bin)"),
    "chromium": ("chromium", "./test.sh installs it (scripts/setup.sh --test; Debian package chromium)"),
}


def require(renderer: str) -> str | None:
    program, hint = RENDERERS[renderer]
    if program is not None and shutil.which(program) is None:
        pytest.fail(f"{program} is missing: {hint}")
    return program


def qimage_rgb(img) -> np.ndarray:
    """A QImage as uint8[h, w, 3]."""
    from PySide6 import QtGui

    img = img.convertToFormat(QtGui.QImage.Format.Format_RGB888)
    w, h, stride = img.width(), img.height(), img.bytesPerLine()
    return (
        np.frombuffer(img.constBits(), np.uint8, count=stride * h)
        .reshape(h, stride)[:, : 3 * w]
        .reshape(h, w, 3)
        .copy()
    )


def png_rgb(path) -> np.ndarray:
    from PySide6 import QtGui

    img = QtGui.QImage(str(path))
    assert not img.isNull(), path
    return qimage_rgb(img)


def rasterize(svg: Path, width: int, height: int, renderer: str) -> np.ndarray:
    """The SVG drawn at ``width`` x ``height`` on white by ``renderer``, as uint8[h, w, 3]."""
    program = require(renderer)
    svg = Path(svg).resolve()
    if renderer == "qtsvg":
        from PySide6 import QtGui, QtSvg

        r = QtSvg.QSvgRenderer(str(svg))
        assert r.isValid(), svg
        img = QtGui.QImage(width, height, QtGui.QImage.Format.Format_RGB32)
        img.fill(QtGui.QColor("white"))
        painter = QtGui.QPainter(img)
        r.render(painter)
        painter.end()
        return qimage_rgb(img)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "out.png"
        if renderer == "rsvg":
            cmd = [program, "-w", str(width), "-h", str(height), "-b", "white", "-o", str(out), str(svg)]
        else:  # the SVG as an image of the page's size, as a browser shows it in a web page
            page = Path(tmp) / "page.html"
            page.write_text(
                "<html><body style='margin:0;background:white'>"
                f"<img src='{svg.as_uri()}' style='display:block;width:{width}px;height:{height}px'>"
                "</body></html>"
            )
            cmd = [program, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
                   "--force-device-scale-factor=1", f"--user-data-dir={tmp}/profile",
                   f"--window-size={width},{height}", f"--screenshot={out}", page.as_uri()]  # fmt: skip
        done = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
        assert done.returncode == 0 and out.exists(), f"{renderer} failed: {done.stderr[-2000:]}"
        rgb = png_rgb(out)
    assert rgb.shape[:2] == (height, width), (renderer, rgb.shape)
    return rgb


def ink(rgb: np.ndarray) -> dict[str, np.ndarray]:
    """Masks of the kinds of ink, each pixel of one kind at most: one per 30° of hue among the
    saturated pixels (curves, symbols, maps), and ``dark``: the grey to black others (axes,
    ticks, text; a 1-pixel line that a renderer puts across two pixels stays in it)."""
    f = rgb.astype(np.float32) / 255
    hi, lo = f.max(axis=2), f.min(axis=2)
    lum = f @ np.float32([0.299, 0.587, 0.114])
    sat = (hi - lo) / np.maximum(hi, 1e-6)
    coloured = (sat > 0.5) & (hi > 0.3)
    masks = {"dark": (lum < 0.75) & ~coloured}
    r, g, b = f[..., 0], f[..., 1], f[..., 2]
    span = np.maximum(hi - lo, 1e-6)
    hue = (
        np.where(hi == r, (g - b) / span % 6, np.where(hi == g, (b - r) / span + 2, (r - g) / span + 4)) * 60
    )
    for start in range(0, 360, 30):
        masks[f"hue {start}-{start + 30}"] = coloured & (hue >= start) & (hue < start + 30)
    return masks


def dilate(mask: np.ndarray, r: int) -> np.ndarray:
    """``mask`` grown by ``r`` pixels (a square)."""
    h, w = mask.shape
    padded = np.pad(mask, r)
    out = np.zeros_like(mask)
    for dy in range(2 * r + 1):
        for dx in range(2 * r + 1):
            out |= padded[dy : dy + h, dx : dx + w]
    return out


def _core(masks: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Each mask less the pixels next to ink of another kind: where two colours meet,
    antialiasing blends them into a hue of neither (crimson on yellow gives orange), more or less
    in each renderer; those fringes say nothing of where a mark is."""
    kinds = list(masks)
    label = np.full(next(iter(masks.values())).shape, -1, np.int16)
    for i, kind in enumerate(kinds):
        label[masks[kind] & (label < 0)] = i
    padded = np.pad(label, 1, constant_values=-1)
    h, w = label.shape
    mixed = np.zeros(label.shape, bool)
    for dy in range(3):
        for dx in range(3):
            other = padded[dy : dy + h, dx : dx + w]
            mixed |= (other >= 0) & (other != label)
    return {kind: masks[kind] & ~mixed for kind in kinds}


def compare(png: np.ndarray, raster: np.ndarray, tolerance: int = 3, least: int = 100) -> dict[str, tuple]:
    """Per kind of ink with at least ``least`` pixels in either picture (fewer: antialiasing's
    fringes, not a mark of their own): (pixels in the PNG, pixels in the raster, share of the
    PNG's found in the raster, share of the raster's found in the PNG), within ``tolerance``
    pixels. The shares count the pixels away from ink of another kind (:func:`_core`)."""
    assert png.shape == raster.shape, (png.shape, raster.shape)
    a, b = ink(png), ink(raster)
    core_a, core_b = _core(a), _core(b)
    out = {}
    for kind in a:
        na, nb = int(a[kind].sum()), int(b[kind].sum())
        ca, cb = int(core_a[kind].sum()), int(core_b[kind].sum())
        if max(ca, cb) < least:
            continue
        found = (core_a[kind] & dilate(b[kind], tolerance)).sum() / ca if ca else 0.0
        kept = (core_b[kind] & dilate(a[kind], tolerance)).sum() / cb if cb else 0.0
        out[kind] = (na, nb, round(float(found), 3), round(float(kept), 3))
    return out


def mismatches(
    png: np.ndarray, raster: np.ndarray, share: float = 0.9, tolerance: int = 3
) -> dict[str, tuple]:
    """The kinds of ink of :func:`compare` where less than ``share`` of either picture's pixels
    is found in the other: empty when the raster shows what the PNG shows."""
    return {k: v for k, v in compare(png, raster, tolerance).items() if min(v[2], v[3]) < share}
