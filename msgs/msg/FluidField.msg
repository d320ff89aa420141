# The fluid field on the staggered MAC grid, published at a lower rate for recording and viewing.
# u on vertical faces ((nx+1) x nz, row-major, x fastest), w on horizontal faces (nx x (nz+1)),
# pressure and mixture density at cell centres (nx x nz). The grid spans 0 <= x <= nx dx, 0 <= z <= nz dz.
# A 3D field (contract version 4, ny > 0) holds each array with x fastest, then y, then z:
# u (nx+1) x ny x nz, v nx x ny_v x nz (ny_v = ny when periodic_y, else ny+1),
# w nx x ny x (nz+1), pressure and density nx x ny x nz. 2D fields have ny = 0, dy = 0 and v empty.
uint32 version          # contract version (4)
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
uint32 ny               # cells along y (0 for a 2D field)
float64 dy              # cell length along y (m)
uint8 periodic_y        # 1 when the field is periodic in y (3D)
float64[] v             # (m/s), 3D only
