"""One side-view frame of a Peirce cantilever -> centreline, overhang, Peirce and elastica l_eg.

The kernel lives in :mod:`foldvision.cantilever` (one module per stage; its docstring has the
method); this module keeps the original import path:

>>> from foldvision.measure_cantilever import CantileverFrameResult, measure_cantilever_frame
>>> measure_cantilever_frame("not an image", mm_per_px=0.1).status
'bad_input'
"""
from .cantilever import CantileverFrameResult, measure_cantilever_frame

__all__ = ["CantileverFrameResult", "measure_cantilever_frame"]
