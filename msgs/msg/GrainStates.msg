# Grain states at the end of coupling interval `step` (t = step * interval), published by the DEM.
# Flat arrays, one entry per grain, all in the same grain order. SI units.
# ids, diameter and density do not change during a run: they are filled in the grain states of step 0
# (every copy of them) and empty in all later ones; keep those of step 0 (contract version 2).
# A step travels in parts of at most 900 grains (contract version 3): this message holds the grains
# first .. first + len(x) - 1 of the step's total; the step is complete once its parts hold all total
# grains, each once. A whole step is one part with first 0.
uint32 version          # contract version (4)
uint64 step             # coupling step index
float64 time            # simulated time (s)
uint32 first            # index of this part's first grain in the step's grain order
uint32 total            # grains of the whole step
uint32[] ids            # stable grain ids (step 0 only)
float64[] x             # centre x (m)
float64[] z             # centre z, up (m)
float64[] vx            # velocity x (m/s)
float64[] vz            # velocity z (m/s)
float64[] omega         # angular velocity about y, anticlockwise in the x-z plane (rad/s)
float64[] diameter      # diameter (m) (step 0 only)
float64[] density       # material density (kg/m^3) (step 0 only)
float64[] fluid_fx      # fluid force on the grain averaged over the interval that ended, x (N)
float64[] fluid_fz      # same, z (N)
float64[] contact_fz    # vertical contact force averaged over the interval that ended (N)
float64[] y             # centre y, across the tank (m) (3D only)
float64[] vy            # velocity y (m/s) (3D only)
float64[] spin_x        # angular velocity vector, x component, right-handed (rad/s) (3D only)
float64[] spin_y        # same, y component (3D only)
float64[] spin_z        # same, z component (3D only)
float64[] fluid_fy      # fluid force averaged over the interval that ended, y (N) (3D only)
