"""Wrinkles: fine-scale furrows carved into height images (Sections 5.2-5.4, Equation 1),
large-scale Bezier wrinkles (Section 6, Equation 2), their placement, adaptive refinement
and the wrinkled mesh.
"""
