"""What `aerial-cap compare` compares by default: scenarios and methods (core/baselines/methods.REGISTRY)."""

SCENARIOS = ("u_trap", "cluttered", "pipe")
METHODS = ("control-aware", "nsb", "kinematic", "kinematic-joint", "kinodynamic-RRT", "kinodynamic-KPIECE1",
           "kinodynamic-EST")
OPTIONAL_METHODS = ("kinematic+vehicle",)
KINEMATIC = ("kinematic", "kinematic+vehicle", "kinematic-joint")
