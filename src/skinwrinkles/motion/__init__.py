"""Animation (Section 4): skeletons with linear blend skinning, Waters' muscles, blend
shapes, and keyframed clips.
"""
