"""The body-part mesh (Section 4): the Mesh object and its checks, shared geometry (normals,
the seam rule of periodic texture space), and the bundled MakeHuman and ICT-FaceKit parts.
"""
