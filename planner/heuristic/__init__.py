"""The paper's heuristic tendon sequencing (Table 3) and its replay at the motors' rate; builds on planner.core."""
