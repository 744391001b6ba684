"""The controller u = Gamma_DY(q, v, Gamma_IK(q, v, x_y^d)) (paper Sec. III and V).

* `tasks`: composable tasks y = f_y(q) (eq. (3)) and their references;
* `controllers`: second-order inverse kinematics Gamma_IK (eq. (7)) and feedback linearization Gamma_DY;
* `gains`: the gains, read from the robot's YAML.
"""
