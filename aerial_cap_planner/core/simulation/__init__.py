"""The closed loop, simulated: the planner's steering engine (paper Sec. VI-A, steps 2 and 3).

* `plant`: the true dynamics (1) with saturated inputs and a disturbance wrench;
* `validity`: the constraints a simulated motion must satisfy, and their verdicts;
* `compiled_loop`: the fused controller + plant step in numba;
* `simulator`: `ClosedLoopSimulator`, the controller on its model driving the plant, checked every 10 ms;
* `closed_loop`: `ClosedLoop`, everything a scenario needs assembled (plant model, controller, collision).
"""
