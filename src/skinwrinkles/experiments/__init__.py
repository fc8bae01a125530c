"""The paper's validation (Section 8): mesh-to-mesh distance and the forehead
experiment of Figures 11 and 12.
"""
