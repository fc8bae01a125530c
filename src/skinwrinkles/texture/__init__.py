"""Texture space (Section 4): the one-to-one map of the mesh into the unit square (planar,
cylindrical, harmonic, LSCM), its quality report, the TextureSpace object and rasterisation.
"""
