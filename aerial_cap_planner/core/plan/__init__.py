"""A plan, once found: the result, its file format and its re-execution.

* `result`: `Plan` and `PlannedTrajectory` (task trajectory, predicted motion, statistics);
* `file_format`: plan.json;
* `verification`: executing a plan file again through the closed loop.
"""
