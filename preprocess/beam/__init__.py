"""The beam route's preprocess: centreline + section -> beam FE model (numpy/scipy, no mesh)."""
