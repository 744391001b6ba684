"""The control-aware planner (paper Sec. IV and VI, Algorithm 1).

* `task_space`, `search_space`: the task space X_y the RRT searches and its map to the controller's task,
  with the flexible extension of Sec. IV;
* `trajectory`: the snap-limited minimum-time local trajectories (Sec. VI-A step 1);
* `metric`: the quasi-metric for the nearest vertex (Sec. VI-B), and its pruned exact search;
* `neighbors`: the nearest-vertex index of large trees (approximate above 2 000 vertices);
* `planner`: `ControlAwarePlanner`, Algorithm 1;
* `shortcut`: control-aware shortcutting of a found plan;
* `ompl_planner`: the planner as an OMPL `Planner`, for SimpleSetup and Benchmark.
"""
