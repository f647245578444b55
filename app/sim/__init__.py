"""The vehicle simulation: terrain, pymunk world, VMT sensing, gradient field, control loop."""
