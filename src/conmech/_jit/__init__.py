"""Generated and compiled code: SymPy model functions as kernels (:mod:`.codegen`) and the
rigid-body tree algorithms (:mod:`.tree`)."""
