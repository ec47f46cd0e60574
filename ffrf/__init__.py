"""ffrf: flexible multibody dynamics by the floating frame of reference formulation.

The application on top of the three stages: the `ffrf` command (cli), the main job (pipeline)
and speed–accuracy studies (study, study_runner). The stages are packages of their own:
  preprocess  geometry -> mesh -> FE body model (gmsh, dolfinx)
  reduce      FE body model -> ROM file (SLEPc)
  multibody   scene -> motion (numpy, scipy, h5py, numba)
and what they share (scene file, file formats, errors, progress) is the `contracts` package.
"""

__version__ = "0.1.0"
