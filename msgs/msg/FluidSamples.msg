# Fluid velocity and mixture density at each grain centre, in the order of the GrainStates of the
# same step, published by the fluid.
# In parts like GrainStates (contract version 3): the entries of grains first .. first + len(u) - 1
# of the step's total; any split that covers every grain once is an answer.
uint32 version          # contract version (4)
uint64 step             # coupling step index (the GrainStates it answers)
float64 time            # simulated time (s)
uint32 first            # index of the first grain these entries belong to
uint32 total            # grains of the whole step
float64[] u             # fluid velocity x at each grain (m/s)
float64[] w             # fluid velocity z at each grain (m/s)
float64[] density       # mixture density at each grain (kg/m^3)
float64[] v             # fluid velocity y at each grain (m/s): 3D runs only (contract version 4), empty in 2D
