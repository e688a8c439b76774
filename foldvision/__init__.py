"""foldvision: soft folds of heavy elastic sheets, from frames to theory.

The package is a pipeline of stages (see ``DESIGN.md``); the theory lives in
:mod:`foldvision.theory` and needs neither OpenCV nor matplotlib.
"""
__version__ = "0.1.0"
