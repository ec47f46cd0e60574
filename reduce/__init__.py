"""reduce: FE body model -> ROM file (SLEPc modal reduction and the FFRF invariants).

Not built yet: issue 3.
"""
