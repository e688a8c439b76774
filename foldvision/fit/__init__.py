"""Fits of measurements against the theory: l_eg from fold shapes (:mod:`.shape_l_eg`)."""
