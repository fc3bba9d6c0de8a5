"""The optimal planner: settings, the OCP, its Hessian, the SCP loop, references, attach; builds on planner.core."""
