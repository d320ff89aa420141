# The fluid field on the staggered MAC grid, published at a lower rate for recording and viewing.
# u on vertical faces ((nx+1) x nz, row-major, x fastest), w on horizontal faces (nx x (nz+1)),
# pressure and mixture density at cell centres (nx x nz). The grid spans 0 <= x <= nx dx, 0 <= z <= nz dz.
uint32 version          # contract version (3)
uint64 step             # coupling step index
float64 time            # simulated time (s)
uint32 nx               # cells along x
uint32 nz               # cells along z
float64 dx              # cell width (m)
float64 dz              # cell height (m)
float64[] u             # (m/s)
float64[] w             # (m/s)
float64[] pressure      # (Pa), relative to hydrostatic
float64[] density       # (kg/m^3)
