"""Wrinkles in motion (Section 7): shrinkage (Equation 4), amplitude modulation
(Equation 5) and the per-frame update of an animated, wrinkled part.
"""
