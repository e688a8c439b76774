"""One side-view frame of a Peirce cantilever -> centreline, overhang, Peirce and elastica l_eg.

A strip leaves a clamp at one side of the image (its tangent at ``clamp_angle_deg`` to the
horizontal, positive up) and overhangs under its own weight. :func:`measure_cantilever_frame`
finds it, traces a sub-pixel centreline from the clamp to the free end, and measures:

- the overhang L (arc length, clamp to free end) and the chord angle theta = atan(-y_end /
  x_end) (droop of the clamp-to-tip line);
- Peirce's bending length c = L (cos(theta/2) / (8 tan theta))^(1/3) and, given the areal
  weight W, the rigidity per width G = W c^3 (ASTM D1388, the reference tool's formula);
- the heavy elastica fitted to the whole centreline (:func:`~foldvision.theory.fit_cantilever`
  with the known clamp angle and the measured L): l_eg, its uncertainty, the RMS
  point-to-curve residual, and the rigidity per width W l_eg^3.

Which line is the centreline
----------------------------
A strip photographed from the side shows its *edge* (the cut side, the strip's thickness seen
edge-on: here the bright band) and, when the camera is a little off the strip's plane, part of
its broad *face* in perspective (a dimmer band beside the edge, widening where the strip is
farther from the camera's axis). The elastica is the shape of every material line across the
width; the edge nearest the camera is one such line, lying in one plane, the plane in which
the camera's mm-per-pixel calibration holds. The face is the same curve swept across the
width and foreshortened by perspective: its apparent width, its far boundary and its middle
all depend on the viewing geometry, not on the bending. So the centreline measured here is the
middle of the edge band (the middle of the thickness at the near edge), and the face is
excluded on purpose: its level is far below the edge's (here 30-45 against 255), so the
hysteresis thresholds leave it out of the mask, and the sub-pixel position across the line is
the centroid of the profile's part above half its peak, in which a face below half the
edge's level has no weight at all. The same holds for the reference tool, whose Otsu
threshold keeps only the bright edge.

Method (all in pixels; x = column, y = row, origin at the centre of pixel (0, 0))
--------------------------------------------------------------------------------------
Each step is described in full in its module's docstring.

1. Work image: grey float; a strip clamped on the right is handled by mirroring the image,
   so both sides run the identical computation (results are mirrored back exactly)
   (:mod:`.kernel`).
2. Detection on a block-averaged copy: background from block medians, residual, noise; for
   each polarity a hysteresis mask, the strip the elongated component at the clamp side
   (:mod:`.segment`).
3. The path: Dijkstra through the component from the clamp to its far end, with a medial
   cost so that fibres are side branches it has no reason to enter (:mod:`.segment`).
4. Sub-pixel centreline in two passes: centroids of the profiles across the line above half
   their peak, non-ridge and odd-width profiles dropped, least-squares cubic splines in arc
   length, cut before a sharp turn into a fibre at the end (:mod:`.centerline`).
5. Free end: where the residual integrated across the band's core falls halfway from the
   strip's level to what follows, along the end's last straight stretch; the tip across the
   line from the free end's mechanics, c0 + c1 a + c4 a^4 (:mod:`.free_end`).
6. Clamp: where the line, fitted with the known clamp tangent, crosses the image edge; or
   the given clamp point, the centreline then starting at its foot (:mod:`.clamp`).
7. L = the spline's arc length (densely sampled) plus the two short straight pieces to the
   clamp and to the tip; Peirce with the reference formula; the elastica fitted with the
   known clamp angle and the measured L (:func:`.fit.fit_uncertainty` gives its error bar)
   (:mod:`.fit`).

Failures (no strip, strip not at the clamp side, free end outside the image, a frame that is
not an image) return a result with ``status`` saying why and NaNs; the kernel never raises on
a bad frame (argument errors, such as a negative ``mm_per_px``, do raise ``ValueError``).

Measured here (1 core; ``tests/test_measure_cantilever.py`` and random sweeps of 200 frames):
on synthetic strips 2-10 px thick, L / l_eg 1 to 5, clamp angles -10 to 30 deg, 1-3 % noise,
fibres, dust, a shadow, either side, either polarity: centreline 0.02-0.1 px RMS, tip median
0.04 px (worst 1.4 px, a fibre lying along the end), l_eg within 0.2 %, the error bar's pulls
of RMS ~0.8. ~120 ms on the 2193 x 1294 real photograph (40-80 ms of it the elastica fit).

Modules, one per stage (data flow one way; only :mod:`.kernel` knows the order)
--------------------------------------------------------------------------------
- :mod:`.result`: :class:`CantileverFrameResult`, and the failure a stage raises;
- :mod:`.sampling`: image sampling, the background grid, Otsu, polylines (shared tools);
- :mod:`.segment`: background, noise, the strip's component and its medial path (2, 3);
- :mod:`.centerline`: the profiles across the line, both passes, the splines (4);
- :mod:`.free_end`: the end along the last stretch, the tip across it (5);
- :mod:`.clamp`: the clamp point on the image edge, or the given one (6);
- :mod:`.robust`: robust least squares with correlated residuals (5, 6, 7);
- :mod:`.fit`: Peirce, the elastica fit and its error bar, the rigidities (7);
- :mod:`.kernel`: :func:`measure_cantilever_frame`, argument checks and the stages in order.
"""
from .kernel import measure_cantilever_frame
from .result import CantileverFrameResult

__all__ = ["CantileverFrameResult", "measure_cantilever_frame"]
