"""Rendering (Section 8): the moderngl renderer and its GLSL shaders, the orbit camera and
skin colour from melanin and hemoglobin (Equation 6).
"""
