"""The optimal planner, built on planner.core (it imports no other method).

``params`` (every setting: task, problem = cache key, solver loop; the option factory),
``layout`` (named blocks stacked into vectors), ``problem`` (the OCP, read top to bottom),
``hessian`` (its stage-wise Gauss-Newton Hessian), ``scp`` (the collision loop),
``references`` (task references), ``attach`` (standoff and IK), ``cache`` (built problems),
``method`` (plan_optimal). SI units throughout.
"""
