"""The planner's gradient field: toward the goal, round the walls it knows, straight through the ones it does not."""

from __future__ import annotations

from app.sim.planner import GradientField
from app.sim.scenarios import make_terrain


def test_gradient_field_points_round_a_known_wall():
    t = make_terrain("wall_ahead", 0)
    field = GradientField(t)
    # Far from the wall, on the start-goal line, the field points at the goal.
    d = field.direction((10.0, 50.0))
    assert d is not None and d[0] > 0.7
    # In front of the wall, off its middle, it points along the wall toward the nearer end.
    assert field.direction((36.0, 44.0))[1] < -0.9
    assert field.direction((34.0, 55.0))[1] > 0.9
    # Past the wall, straight to the goal again.
    d = field.direction((60.0, 50.0))
    assert d[0] > 0.95
    # Cost-to-go decreases toward the goal.
    assert field.cost((80.0, 50.0)) < field.cost((60.0, 50.0)) < field.cost((10.0, 50.0))
    # The planner does not know hidden walls: there the field points straight through.
    hidden = GradientField(make_terrain("hidden_wall", 0))
    assert hidden.direction((37.0, 50.0))[0] > 0.95
