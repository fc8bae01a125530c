"""Files in and out: mesh files (OBJ, PLY, glTF), images (16-bit PNG, EXR) and output folders
that are written as one transaction.
"""
