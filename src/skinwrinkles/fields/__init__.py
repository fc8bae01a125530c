"""Direction fields (Section 5.1): the user's direction vectors interpolated over the mesh,
as the paper's vectors or as sign-free line fields.
"""
