# Fluid velocity and mixture density at each grain centre, in the order of the GrainStates of the
# same step, published by the fluid.
uint32 version          # contract version (2)
uint64 step             # coupling step index (the GrainStates it answers)
float64 time            # simulated time (s)
float64[] u             # fluid velocity x at each grain (m/s)
float64[] w             # fluid velocity z at each grain (m/s)
float64[] density       # mixture density at each grain (kg/m^3)
