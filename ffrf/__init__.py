"""ffrf: flexible multibody dynamics by the floating frame of reference formulation.

Stages (each a package of its own):
  preprocess  geometry -> mesh -> FE body model (gmsh, dolfinx)
  reduce      FE body model -> ROM file (SLEPc)
  multibody   scene -> motion (numpy, scipy, h5py only)
This package holds what they share: the scene file, input errors, progress and file helpers.
"""

__version__ = "0.1.0"
