"""The closed loop: feedback law, controller, integrator, sampling, sensor noise, simulation."""
