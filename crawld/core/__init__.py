"""The paper's pure core: the CPG cell and network (eq 1–6), gaits, sensory feedback (eq 7),
the extended map (Fig 4, eq 8), turning (eq 9) and its closed loop, phase and stability
analysis, and the safety limits. numpy (and numba) only: no I/O, no clocks, no robot import;
what is robot-specific (joint indices, limits, postures) comes in as arguments."""
