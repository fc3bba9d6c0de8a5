"""An independent second check of a plan folder: its own robot reading, actuation, ODE kinematics, fcl distances."""
