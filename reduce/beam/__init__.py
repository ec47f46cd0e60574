"""The beam route's reduction: beam FE model -> ROM (numpy/scipy, no SLEPc)."""
