"""multibody: scene -> motion, reading only ROM files (numpy, scipy, h5py; never dolfinx,
PETSc or gmsh).
"""
