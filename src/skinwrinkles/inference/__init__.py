"""Wrinkles from motion (issue 15): compression analysis, fields and large wrinkles.

:mod:`~skinwrinkles.inference.compression` measures the 2D strain of each
pose in texture space; :mod:`~skinwrinkles.inference.tracing` traces curves
through its ridges and fits Beziers; :mod:`~skinwrinkles.inference.infer`
turns both into scene entries, and :mod:`~skinwrinkles.inference.scenes`
does it for a scene's animation or plain mesh files.
"""
