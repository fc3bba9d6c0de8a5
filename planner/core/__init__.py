"""Plan types, target choice, acceptance, metrics, schedules, verify, robot-in-world, engage; imports no method."""
