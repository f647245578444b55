"""The vehicle simulation: terrain, pymunk world, VMT sensing, gradient field, the gymnasium env and its policies.

Importing it registers ``finegrain/Vehicle-v0`` (``finegrain.sim.env:VehicleEnv``) with gymnasium."""

import gymnasium

ENV_ID = "finegrain/Vehicle-v0"  # finegrain.sim.env.ENV_ID

if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="finegrain.sim.env:VehicleEnv")
