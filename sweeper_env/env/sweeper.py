"""SweeperEnv: drive a forward-only unicycle around the CUMCM-2012 obstacles in minimum time."""

from __future__ import annotations

import math
from functools import lru_cache
from pathlib import Path as FilePath
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from sweeper_env import geometry
from sweeper_env.env import optimum
from sweeper_env.planner import PlanningError, planner_for, task_points
from sweeper_env.planner.field import TourDistance
from sweeper_env.planner.path import Arc, Line
from sweeper_env.robot import integrate, speed_limit
from sweeper_env.scene import Scene, SceneError, default_scene, load_scene
from sweeper_env.world import World

TASKS = ("O-A", "O-B", "O-C", "O-A-B-C-O", "random")


class SweeperEnv(gym.Env):
    """
    ## Description

    A sweeping robot starts at O(0, 0) of an 800 x 800 plane with twelve obstacles (2012 CUMCM problem D)
    and must reach a target, or visit A, B, C and come back, in minimum time. It only drives forward, turns
    on radius >= 10, keeps >= 10 from every obstacle and stays in the square; on a turn of radius rho it
    rolls over above v(rho) = 5 / (1 + exp(10 - 0.1 rho^2)). An exact planner gives the optimum for every
    start, so ``info`` reports how far from it the episode was.

    ## Action Space

    ``Box(-1, 1, (2,))``, held for ``control_period`` seconds (default 0.5) and integrated exactly:

    | index | meaning | -1 | +1 |
    |---|---|---|---|
    | 0 | forward speed | 0 | 5 |
    | 1 | curvature (1 / turning radius) | -1/10 (right) | +1/10 (left, counter-clockwise) |

    Actions outside [-1, 1] are clipped; NaN or infinite actions raise ``ValueError``.

    ## Observation Space

    ``obs_mode="flat"`` (default): one ``Box`` of ``12 + n_rays`` entries, all within [-1, 1]; ``"dict"``:
    the same as named entries.

    | entries | name | meaning |
    |---|---|---|
    | 0-1 | position | x, y scaled from the bounds to [-1, 1] |
    | 2-3 | heading | cos, sin of the heading |
    | 4 | speed | last speed / 5 |
    | 5 | curvature | last curvature / (1/10) |
    | 6 | speed_limit | rollover limit at the last curvature / 5 |
    | 7-11 | goal | next target in the robot frame (forward, left) / diagonal, its distance / diagonal, and the cos, sin of its bearing |
    | 12- | lidar | ranges / ``lidar_range`` over ``lidar_fov_deg`` (0 = touching, 1 = nothing in range) |

    ## Rewards

    Minimum time: ``-elapsed`` each step (to the exact moment the goal is reached in the last one), plus
    ``shaping * (d(s) - d(s')) / 5`` with ``d`` the planner's shortest distance-to-go (potential-based, Ng et
    al. 1999, with d = 0 at the goal), and ``-penalty`` when a collision, rollover or leaving the square
    ends the episode. The default penalty exceeds the time limit, so every success returns more than every
    failure. Each term of each step is in ``info["reward_terms"]``.

    ## Starting State

    The task's start (O) with zero speed; heading: the first heading of the planner's fastest path
    (``start_heading=None``), uniform over headings whose first 10 units are legal (``"random"``), or a
    number in radians. ``reset(options={"start": (x, y), "heading": rad, "goal": (x, y)})`` overrides them.

    ## Episode End

    Terminated on reaching the goal (the last waypoint, in order, for the tour), on a collision (the swept
    motion comes closer than 10 to an obstacle), a rollover or leaving the square; with
    ``terminate_on_violation=False`` violations only add to ``info["cost"]`` (as in Safety-Gymnasium).
    Truncated after ``time_limit_factor`` times the optimal time's upper bound (the shortest path's time).

    ## Version History

    * v0: initial release.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 20}

    def __init__(
        self,
        task: str = "O-A",
        scene: Scene | str | FilePath | None = None,
        obs_mode: str = "flat",
        render_mode: str | None = None,
        control_period: float = 0.5,
        n_rays: int = 32,
        lidar_range: float = 200.0,
        lidar_fov_deg: float = 360.0,
        goal_tolerance: float = 2.0,
        time_limit_factor: float = 3.0,
        terminate_on_violation: bool = True,
        speed_limiter: bool = False,
        start_heading: float | str | None = None,
        shaping: float = 1.0,
        penalty: float | None = None,
        field_spacing: float = 8.0,
        optimal_time: str | None = None,
    ):
        if task not in TASKS:
            raise ValueError(f"unknown task {task!r}; choose one of {TASKS}")
        if obs_mode not in ("flat", "dict"):
            raise ValueError(f"unknown obs_mode {obs_mode!r}; use 'flat' or 'dict'")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"unknown render_mode {render_mode!r}; use one of {self.metadata['render_modes']}")
        if task == "random":
            start_heading = "random" if start_heading is None else start_heading
        optimal_time = optimal_time or "fastest"
        if optimal_time not in ("fastest", "shortest"):
            raise ValueError(f"optimal_time must be 'fastest' or 'shortest', got {optimal_time!r}")
        for name, value in (("control_period", control_period), ("lidar_range", lidar_range),
                            ("goal_tolerance", goal_tolerance), ("time_limit_factor", time_limit_factor),
                            ("field_spacing", field_spacing)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number, got {value!r}")
        if not (isinstance(n_rays, int) and n_rays >= 0):
            raise ValueError(f"n_rays must be a non-negative integer, got {n_rays!r}")
        if not 0 < lidar_fov_deg <= 360:
            raise ValueError(f"lidar_fov_deg must be in (0, 360], got {lidar_fov_deg!r}")
        if not (start_heading is None or start_heading == "random" or isinstance(start_heading, (int, float))):
            raise ValueError(f"start_heading must be None, 'random' or radians, got {start_heading!r}")
        if penalty is not None and not penalty >= 0:
            raise ValueError(f"penalty must be non-negative, got {penalty!r}")

        self.scene = load_scene(scene) if isinstance(scene, (str, FilePath)) else (scene or default_scene())
        self.task = task
        self.obs_mode = obs_mode
        self.render_mode = render_mode
        self.dt = float(control_period)
        self.n_rays = n_rays
        self.lidar_range = float(lidar_range)
        self.lidar_fov = math.radians(lidar_fov_deg)
        self.goal_tolerance = float(goal_tolerance)
        self.time_limit_factor = float(time_limit_factor)
        self.terminate_on_violation = terminate_on_violation
        self.speed_limiter = speed_limiter
        self.start_heading = start_heading
        self.shaping = float(shaping)
        self.optimal_time_kind = optimal_time
        self.field_spacing = float(field_spacing)
        self.v0 = self.scene.max_speed
        self.k_max = 1.0 / self.scene.min_turn_radius
        x0, y0, x1, y1 = self.scene.bounds
        self._diag = math.hypot(x1 - x0, y1 - y0)
        self.planner = planner_for(self.scene)
        self.points = None if task == "random" else [np.asarray(p, float) for p in task_points(self.scene, task)]
        self._tour_distance = None
        if self.points is not None:
            self._tour_distance = _tour_distance(self.scene, tuple(map(tuple, self.points)), self.field_spacing)
        # None: one more than the episode's time limit. A success returns -T + d0/v0 >= -limit + d0/v0 and a
        # failure at most d0/v0 - penalty, so every success beats every failure from the same start.
        self.penalty = penalty
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        entries = {
            "position": 2, "heading": 2, "speed": 1, "curvature": 1, "speed_limit": 1, "goal": 5, "lidar": n_rays,
        }
        low = {"lidar": 0.0, "speed": 0.0, "speed_limit": 0.0}
        if obs_mode == "flat":
            size = sum(entries.values())
            lo = np.concatenate([np.full(n, low.get(k, -1.0)) for k, n in entries.items()]).astype(np.float32)
            self.observation_space = spaces.Box(lo, np.ones(size, np.float32), dtype=np.float32)
        else:
            self.observation_space = spaces.Dict(
                {k: spaces.Box(low.get(k, -1.0), 1.0, (n,), np.float32) for k, n in entries.items()}
            )
        self.world: World | None = None
        self._renderer = None
        self._state = None

    # -- episode --------------------------------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = set(options) - {"start", "heading", "goal"}
        if unknown:
            raise ValueError(f"unknown reset options {sorted(unknown)}; use 'start', 'heading', 'goal'")
        self.world = World(self.scene)  # rebuilt every reset, so nothing carries over between episodes
        if self.points is not None:
            points = list(self.points)
        else:
            points = self._random_task()
        if "start" in options:
            points[0] = self.scene.check_point(options["start"], "start")
        if "goal" in options:
            goal = self.scene.check_point(options["goal"], "goal")
            points = [points[0], goal] if len(points) == 2 or self.points is None else points[:-1] + [goal]
        if np.hypot(*(points[-1] - points[0])) < 1e-9 and len(points) == 2:
            raise ValueError("start and goal coincide")
        heading = options.get("heading", self.start_heading)
        self._optimum_heading = heading  # None: the fastest path's own heading, whose optimum is that path
        if heading == "random":
            heading = self._random_heading(points)
        elif heading is None:
            heading = float(optimum.fastest(self.scene, points, None)["start_heading"])
        if self._optimum_heading is not None:
            self._optimum_heading = heading
        heading = float(heading)
        if not math.isfinite(heading):
            raise ValueError(f"heading must be finite, got {heading!r}")
        self.targets = points[1:]
        fixed = self.points is not None and all(np.array_equal(a, b) for a, b in zip(points, self.points))
        if fixed:
            self._distance = self._tour_distance
        else:
            self._distance = TourDistance(self.planner.graph, points, spacing=None)  # exact: no grid to build
        try:
            shortest = optimum.shortest(self.scene, points, heading)
        except PlanningError as exc:
            raise PlanningError(f"reset: start heading {heading:g} rad has no legal path ({exc})") from None
        self._optimal_length = shortest.length
        self._shortest_time = shortest.duration(self.v0)
        self._points = points
        self._start_heading = heading
        self.time_limit = self.time_limit_factor * self._shortest_time
        self._penalty = self.penalty if self.penalty is not None else self.time_limit + 1.0
        x, y = float(points[0][0]), float(points[0][1])
        self._state = {"x": x, "y": y, "heading": heading, "speed": 0.0, "curvature": 0.0, "stage": 0,
                       "time": 0.0, "distance": 0.0, "cost": 0.0, "min_clearance": self.world.clearance(x, y)}
        self._dtg = self._distance_to_go(x, y, 0)
        self.trail = [(x, y)]
        obs = self._observation()
        info = {"elapsed_time": 0.0, "distance": 0.0, "clearance": self._state["min_clearance"], "cost": 0.0,
                "start": (x, y), "start_heading": heading, "goal": tuple(self.targets[-1])}
        if self.render_mode == "human":
            self.render()
        return obs, info

    def _random_task(self) -> list[np.ndarray]:
        x0, y0, x1, y1 = self.scene.bounds
        rng = self.np_random
        pts = []
        while len(pts) < 2:
            p = rng.uniform([x0, y0], [x1, y1])
            if self.scene.clearance_at(p[None])[0] < self.scene.clearance:
                continue
            if pts and np.hypot(*(p - pts[0])) < 50.0:
                continue
            pts.append(p)
        return pts

    def _random_heading(self, points: list[np.ndarray]) -> float:
        """A heading drawn uniformly among those from which a legal path reaches the targets."""
        start = points[0]
        for _ in range(200):
            h = float(self.np_random.uniform(-math.pi, math.pi))
            end = start + self.scene.min_turn_radius * np.array([math.cos(h), math.sin(h)])
            if not (self.scene.inside_bounds(end[None])[0] and self.world.motion_clearance(Line(start, end)) >= self.scene.clearance):
                continue  # cheap rejection first: the first 10 units straight ahead must be legal
            try:
                optimum.shortest(self.scene, points, h)
            except PlanningError:
                continue
            return h
        raise SceneError(f"no heading from start {tuple(start)} has a legal path to the targets (200 draws)")

    def _distance_to_go(self, x: float, y: float, stage: int) -> float:
        return self._distance.at(x, y, stage)

    # -- step -----------------------------------------------------------------------------------------

    def step(self, action):
        if self._state is None:
            raise RuntimeError("call reset() before step()")
        try:
            a0, a1 = (float(v) for v in np.ravel(action))
        except (TypeError, ValueError):
            raise ValueError(f"action must have 2 entries (speed, curvature), got {action!r}") from None
        if not (math.isfinite(a0) and math.isfinite(a1)):
            raise ValueError(f"action must be finite, got {action!r}")
        a0, a1 = min(max(a0, -1.0), 1.0), min(max(a1, -1.0), 1.0)
        st = self._state
        speed = (a0 + 1.0) * 0.5 * self.v0
        curvature = a1 * self.k_max
        limit = speed_limit(1.0 / abs(float(curvature)), self.v0) if curvature != 0.0 else self.v0
        rollover = speed > limit * (1.0 + 1e-9)
        limited = False
        if rollover and self.speed_limiter:
            speed, rollover, limited = limit, False, True
        x, y, h = st["x"], st["y"], st["heading"]
        length = speed * self.dt
        # Goal first: the step ends at the moment the target is reached.
        target = self.targets[st["stage"]]
        reach = geometry.first_within((x, y), h, curvature, length, target, self.goal_tolerance)
        moved = length if reach is None else reach
        piece = _motion_piece(x, y, h, curvature, moved)
        clearance = self.world.motion_clearance(piece) if piece is not None else math.inf
        collision = clearance < self.scene.clearance - 1e-9
        out_of_bounds = piece is not None and not _inside(piece, self.scene.bounds)
        elapsed = moved / speed if speed > 0 else self.dt
        nx, ny, nh = integrate(x, y, h, speed, curvature, elapsed) if speed > 0 else (x, y, h)
        st.update(x=nx, y=ny, heading=nh, speed=speed, curvature=curvature)
        st["time"] += elapsed
        st["distance"] += moved
        here = self.world.clearance(nx, ny)
        st["min_clearance"] = min(st["min_clearance"], here, clearance)
        violation = collision or rollover or out_of_bounds
        cost = float(collision) + float(rollover) + float(out_of_bounds)
        st["cost"] += cost
        self.trail.append((nx, ny))

        reached_goal = False
        if reach is not None and not (violation and self.terminate_on_violation):
            st["stage"] += 1
            reached_goal = st["stage"] == len(self.targets)
        dtg_next = 0.0 if reached_goal else self._distance_to_go(nx, ny, min(st["stage"], len(self.targets) - 1))
        if not math.isfinite(dtg_next):  # inside a margin the exact distance has no path: never reward that
            dtg_next = self._dtg + moved
        terms = {"time": -elapsed, "shaping": self.shaping * (self._dtg - dtg_next) / self.v0, "penalty": 0.0}
        self._dtg = dtg_next
        terminated = reached_goal
        cause = "goal" if reached_goal else None
        if violation and self.terminate_on_violation:
            terminated = True
            cause = "collision" if collision else ("rollover" if rollover else "out_of_bounds")
            terms["penalty"] = -self._penalty
        truncated = not terminated and st["time"] >= self.time_limit - 1e-9
        if truncated:
            cause = "time_limit"
        reward = float(sum(terms.values()))
        info = {
            "elapsed_time": st["time"], "distance": st["distance"], "clearance": here, "speed": speed,
            "speed_limit": float(limit), "speed_limited": limited, "cost": cost, "reward_terms": terms,
            "stage": st["stage"],
        }
        if terminated or truncated:
            info.update(self._episode_summary(cause))
        if self.render_mode == "human":
            self.render()
        return self._observation(), reward, bool(terminated), bool(truncated), info

    def _episode_summary(self, cause: str) -> dict:
        st = self._state
        success = cause == "goal"
        if self.optimal_time_kind == "fastest":
            best_time = optimum.fastest(self.scene, self._points, self._optimum_heading)["time"]
        else:
            best_time = self._shortest_time
        return {
            "is_success": success, "cause": cause, "path_length": st["distance"], "path_time": st["time"],
            "optimal_length": self._optimal_length, "optimal_time": best_time,
            "length_ratio": st["distance"] / self._optimal_length if success else math.nan,
            "time_ratio": st["time"] / best_time if success else math.nan,
            "min_clearance": st["min_clearance"], "total_cost": st["cost"],
        }

    # -- observation ----------------------------------------------------------------------------------

    def _observation(self):
        st = self._state
        x0, y0, x1, y1 = self.scene.bounds
        x, y, h = st["x"], st["y"], st["heading"]
        c, s = math.cos(h), math.sin(h)
        target = self.targets[min(st["stage"], len(self.targets) - 1)]
        dx, dy = target[0] - x, target[1] - y
        k = st["curvature"]
        limit = speed_limit(1.0 / abs(float(k)), self.v0) if k != 0.0 else self.v0
        parts = {
            "position": (2 * (x - x0) / (x1 - x0) - 1, 2 * (y - y0) / (y1 - y0) - 1),
            "heading": (c, s),
            "speed": (st["speed"] / self.v0,),
            "curvature": (k / self.k_max,),
            "speed_limit": (limit / self.v0,),
            "goal": self._goal_features(c * dx + s * dy, -s * dx + c * dy),
        }
        lidar = self.world.lidar(x, y, h, self.n_rays, self.lidar_range, self.lidar_fov) / self.lidar_range
        if self.obs_mode == "dict":
            out = {k: np.clip(np.asarray(v, np.float32), self.observation_space[k].low, 1.0) for k, v in parts.items()}
            out["lidar"] = lidar.astype(np.float32)
            return out
        head = [min(max(v, -1.0), 1.0) for vals in parts.values() for v in vals]  # off the square in cost mode
        flat = np.empty(self.observation_space.shape[0], np.float32)
        flat[: len(head)] = head
        flat[len(head):] = lidar
        return flat

    def _goal_features(self, forward: float, left: float) -> tuple:
        """Target in the robot frame: (forward, left, distance) / diagonal, then the bearing's cos and sin.

        The bearing stays informative up close, where the scaled offsets shrink to nothing.
        """
        dist = math.hypot(forward, left)
        cb, sb = (forward / dist, left / dist) if dist > 0 else (1.0, 0.0)
        return (forward / self._diag, left / self._diag, dist / self._diag, cb, sb)

    # -- rendering ------------------------------------------------------------------------------------

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        if self._renderer is None:
            from sweeper_env.env.render import Renderer  # pygame only when rendering

            self._renderer = Renderer(self.scene, self.render_mode, self.metadata["render_fps"])
        path = optimum.shortest(self.scene, self._points, self._start_heading) if self._state else None
        return self._renderer.draw(self, path)

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __getstate__(self):
        state = self.__dict__.copy()
        state["_renderer"] = None  # pygame surfaces do not pickle; a copy draws afresh
        return state


@lru_cache(maxsize=16)
def _tour_distance(scene: Scene, points: tuple, spacing: float) -> TourDistance:
    """Grid distance-to-go of a fixed task, built once per process and shared by its environments."""
    return TourDistance(planner_for(scene).graph, [np.array(p) for p in points], spacing)


def _motion_piece(x: float, y: float, heading: float, curvature: float, length: float):
    """The line or arc a constant curvature draws over ``length`` (None for no motion)."""
    if length <= 0:
        return None
    start = np.array([x, y])
    if curvature == 0.0:
        return Line(start, start + length * np.array([math.cos(heading), math.sin(heading)]))
    r = 1.0 / abs(curvature)
    d = 1.0 if curvature > 0 else -1.0
    center = start + d * r * np.array([-math.sin(heading), math.cos(heading)])
    return Arc(center, r, heading - d * math.pi / 2, d * length / r)


def _inside(piece, bounds, tol: float = 1e-9) -> bool:
    """Whether a step's line or arc stays in the rectangle (scalar math: this runs every step)."""
    x0, y0, x1, y1 = bounds
    if isinstance(piece, Line):
        pts = [(piece.start[0], piece.start[1]), (piece.end[0], piece.end[1])]
    else:
        cx, cy, r = piece.center[0], piece.center[1], piece.radius
        a0, a1 = piece.start_angle, piece.start_angle + piece.sweep
        pts = [(cx + r * math.cos(a0), cy + r * math.sin(a0)), (cx + r * math.cos(a1), cy + r * math.sin(a1))]
        d = 1.0 if piece.sweep >= 0 else -1.0
        for k, (ex, ey) in enumerate(((r, 0.0), (0.0, r), (-r, 0.0), (0.0, -r))):
            if ((k * math.pi / 2 - piece.start_angle) * d) % (2 * math.pi) <= abs(piece.sweep):
                pts.append((cx + ex, cy + ey))
    return all(x0 - tol <= px <= x1 + tol and y0 - tol <= py <= y1 + tol for px, py in pts)
