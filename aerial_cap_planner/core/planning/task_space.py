"""The planner's task space and its map to the controller's task (paper Sec. III-IV).

The search space is the inspection surface's coordinates s = (s1, s2) (a plane: in-plane coordinates; a
cylinder: axial position and angle), optionally extended by flexible components taken over from the
controller's null space (vehicle height, vehicle yaw). A task trajectory in these coordinates is mapped to
the controller's reference: the tip position p(s) with its derivatives by the chain rule, the pointing
direction -n(s) when the task requires the last link to be normal to the surface, the vehicle yaw psi(s) that
puts the arm's plane through the normal when the scenario's yaw follows the surface (task.yaw follow;
surfaces.follow_yaw, by the chain rule through n(s) as well), and the extra components unchanged. Trajectories
planned in s therefore keep the tip on the surface by construction.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from aerial_cap_planner.core.scene.surfaces import Surface, follow_yaw
from aerial_cap_planner.core.control.tasks import BASE_YAW, TIP_POINTING, TIP_POSITION, COMPONENTS, Task, TaskReference


def base_task_dim(pointing: bool, yaw_follow: bool = False) -> int:
    """Entries of the base task y^d: the tip position, the tip pointing when the scenario has it, and the vehicle
    yaw when it follows the surface (task.yaw follow); the flexible components (Sec. IV) come after these
    columns."""
    return TIP_POSITION.dim + (TIP_POINTING.dim if pointing else 0) + (BASE_YAW.dim if yaw_follow else 0)


def scenario_base_dim(scenario) -> int:
    """base_task_dim of a scenario's task."""
    return base_task_dim(scenario.pointing, scenario.yaw_follow)


@dataclass(frozen=True)
class TaskSpace:
    """The planner's task space and its map to the controller's task (paper Sec. III-IV): surface coordinates
    (plus flexible components) to the reference of tip position, pointing and the extra components."""
    surface: Surface                 # where the tip centre lies in contact (inspection surface + tip radius)
    pointing: bool
    extra: tuple[str, ...] = ()      # flexible components, in search-space order after s1, s2
    yaw_follow: bool = False         # the base task holds the vehicle yaw psi(s) (task.yaw follow)
    yaw_branch: float = 0.0          # ... taken within pi of this value (surfaces.follow_yaw)

    @staticmethod
    def of(scenario, extra: tuple[str, ...] = ()) -> "TaskSpace":
        """The task space of a scenario's tip surface and task (pointing, task.yaw), with these extra components."""
        return TaskSpace(scenario.tip_surface, scenario.pointing, tuple(extra), scenario.yaw_follow,
                         scenario.yaw_branch if scenario.yaw_follow else 0.0)

    @property
    def surface_dim(self) -> int:
        """Coordinates of the surface: 2 on an inspection surface, 3 in free flight (surfaces.FreeSpace)."""
        return len(self.surface.wrap)

    @property
    def dim(self) -> int:
        return self.surface_dim + len(self.extra)

    @property
    def wrap(self) -> tuple[bool, ...]:
        return tuple(self.surface.wrap) + tuple(COMPONENTS[name].angular for name in self.extra)

    @property
    def base_dim(self) -> int:
        """Columns of the base task in a reference or plan row (see `base_task_dim`)."""
        return base_task_dim(self.pointing, self.yaw_follow)

    def controller_task(self) -> Task:
        components = (TIP_POSITION,) + ((TIP_POINTING,) if self.pointing else ()) + ((BASE_YAW,) if self.yaw_follow
                                                                                     else ())
        return Task(components + tuple(COMPONENTS[name] for name in self.extra))

    def with_extra(self, name: str) -> "TaskSpace":
        if name in self.extra:
            return self
        if self.yaw_follow and name == BASE_YAW.name:
            raise ValueError("base_yaw is already part of the task (task.yaw follow)")
        return replace(self, extra=self.extra + (name,))

    def without_extras(self) -> "TaskSpace":
        return replace(self, extra=())

    def reference(self, t: np.ndarray, x: np.ndarray, xd: np.ndarray, xdd: np.ndarray) -> TaskReference:
        """Controller reference for a task trajectory x(t) (N x dim) in search-space coordinates."""
        k = self.surface_dim
        s, sd, sdd = x[:, :k], xd[:, :k], xdd[:, :k]
        p, pd, pdd = self.surface.point(s, sd, sdd)
        y, yd, ydd = [p], [pd], [pdd]
        if self.pointing:
            n, nd, ndd = self.surface.normal_at(s, sd, sdd)
            y.append(-n)
            yd.append(-nd)
            ydd.append(-ndd)
        if self.yaw_follow:
            psi, psid, psidd = follow_yaw(self.surface, s, sd, sdd, branch=self.yaw_branch)
            y.append(psi[:, None])
            yd.append(psid[:, None])
            ydd.append(psidd[:, None])
        if self.extra:
            y.append(x[:, k:])
            yd.append(xd[:, k:])
            ydd.append(xdd[:, k:])
        return TaskReference(t, np.hstack(y), np.hstack(yd), np.hstack(ydd))

    def hold(self, t: np.ndarray, x: np.ndarray) -> TaskReference:
        """Reference that holds the search-space point x for the instants t."""
        X = np.tile(x, (t.shape[0], 1))
        return self.reference(t, X, np.zeros_like(X), np.zeros_like(X))

    def coordinates(self, tip: np.ndarray) -> np.ndarray:
        """Surface coordinates of a world point (its projection on the surface)."""
        return self.surface.coordinates(tip)


def minimum_jerk(t: np.ndarray, x0: np.ndarray, x1: np.ndarray, duration: float):
    """Quintic rest-to-rest profile x0 -> x1 in `duration` (Flash & Hogan): x, x_dot, x_ddot at t."""
    tau = np.clip(t / duration, 0.0, 1.0)[:, None]
    delta = (x1 - x0)[None, :]
    x = x0 + delta * (10 * tau ** 3 - 15 * tau ** 4 + 6 * tau ** 5)
    xd = delta * (30 * tau ** 2 - 60 * tau ** 3 + 30 * tau ** 4) / duration
    xdd = delta * (60 * tau - 180 * tau ** 2 + 120 * tau ** 3) / duration ** 2
    return x, xd, xdd


def hover_then_move(task_space: TaskSpace, x0: np.ndarray, x1: np.ndarray, hover: float, duration: float,
                    dt: float = 1e-3, settle: float = 0.0) -> TaskReference:
    """Hold x0 for `hover` s, move to x1 along a minimum-jerk profile in `duration` s, hold for `settle` s.

    x0, x1 are search-space points (surface coordinates, then any extra components)."""
    t = np.arange(int(round((hover + duration + settle) / dt)) + 1) * dt
    x, xd, xdd = minimum_jerk(t - hover, np.asarray(x0, float), np.asarray(x1, float), duration)
    return task_space.reference(t, x, xd, xdd)
