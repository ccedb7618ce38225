"""Contact geometry and kinematics: surfaces, Montana's equations, contact constraints."""
