"""Export of a wrinkled scene for other tools: glTF 2.0 or OBJ + MTL with its maps.
"""
