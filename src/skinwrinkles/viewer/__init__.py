"""The interactive viewer: the window (moderngl-window, imgui-bundle), its panels, the
editing model on top of a Session, and the background carving worker.
"""
