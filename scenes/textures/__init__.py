"""Textures as seeded numpy images (UV space), shared by every backend.

A texture is an image over UV in [0, 1]^2 (row 0 at v = 0, as Mitsuba's bitmap reads it).
Values are linear reflectances in [0, 1] (base colour times the pattern), RGB float32.
Procedural kinds are drawn in this package's modules; ``image`` textures (photographs) in
:mod:`scenes.photos`; every kind may end with a colour-space jitter (``hsv``) and fine
``grain``.

While a texture is drawn its colour images are planar, (3, res, res) float64 (R, G, B
planes: numpy then runs whole planes, not three values at a time); a colour that is the
same everywhere is (3,). :func:`texture_image` returns (res, res, 3).

One module per family of painters (:mod:`~scenes.textures.noise`,
:mod:`~scenes.textures.regular`, :mod:`~scenes.textures.organic`,
:mod:`~scenes.textures.cells`, :mod:`~scenes.textures.prints`), the shared planes and UV
grids (:mod:`~scenes.textures.planes`), the colour jitter (:mod:`~scenes.textures.hsv`),
and :mod:`~scenes.textures.paint`, whose table ``PAINTERS`` maps each texture model to
its painter.
"""

from scenes.textures.paint import pattern_image, texture_image

__all__ = ["pattern_image", "texture_image"]
