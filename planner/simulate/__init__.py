"""Hardware-in-the-loop simulation: a schedule through the compiled firmware core against a motor/tendon plant."""
