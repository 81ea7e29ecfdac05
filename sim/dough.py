"""A plastic dough as a height field: rolled by a pin, volume conserved exactly.

The dough is a grid of ``cell`` x ``cell`` columns of height h (m) over the table, the
physics of the roll; PyBullet will only mirror it (issue #9).  A roll presses a pin of
length ``L`` (its axis at angle theta + pi/2, across the roll direction e_u = (cos theta,
sin theta)) to height ``z`` above the table and sweeps it from the roll's centre c along +e_u
to the far edge, then along -e_u to the other one.  In the dough's grid, cell j has

    u_j = (x_j - c) . e_u          (along the roll)
    w_j = (x_j - c) . e_w          (along the pin, e_w = (-sin theta, cos theta))

and belongs to lane k = floor(w_j / cell + 1/2); only lanes with |w| <= L / 2 are under the
pin.  Each step of a stroke advances the pin by one cell, to u = s.  Under it (s - cell/2 <
u <= s + cell/2), a column higher than the pin is pressed down:

    h' = z + r (h - z)             (r = ``springback``: the elastic part comes back)

and its lane's displaced volume dV_k = Σ (h - h') cell² flows along the lane: a fraction
(1 - q) stays in lane k and q / 2 goes to each neighbouring lane (q = ``side_spread``), and
each lane's share is extruded at the lane's edge ahead of the pin: from the lane's first
empty cell (lower than ``edge_height``) on, and the cell before it if that one is thinner,
cells are filled up to the thickness the pin leaves the lane's strip at (a lane that gets
only its neighbours' share: the thicker neighbour's), one after the other.  So a roll makes the
dough longer along the roll and a little wider, without a bow wave in front of the pin (a
deposit just ahead, pressed again at every step, piles up higher than the dough: the
feasibility study saw 36 mm).  Every volume taken is put back, so the total is conserved
to round-off.  A stroke ends when no lane has dough above the pin ahead of it.

Force.  The pin meets the dough over a contact arc of length sqrt(R dh) for a penetration
dh (R the pin's radius, the roll-gap geometry of flat rolling), so the force along the pin's
normal is the dough's resistance ``flow_stress`` (Pa) over the contact area of each lane:

    F = Σ_k sigma_y cell sqrt(R dh_k)      (dh_k the deepest part of lane k above the pin,
                                            under it and a strip ahead, before it is pressed)

the force the robot's force sensing measures while rolling; its mean and peak over a roll
are in :class:`RollResult`.  A pin resting on pressed dough still meets its springback.

A robot's pin.  :class:`Stroke` is one stroke, its lanes fixed where it starts; the
simulation (``sim/dough_scene.py``) starts one where the pin comes down on the dough and
:meth:`Stroke.advance` presses, at the pin's height of the moment, every strip its centre
has passed, and the strip under it again when it has come down lower (a pin that sinks
where it stands).  A pin that turns back or lifts off ends the stroke.  :meth:`DoughModel.roll` is two strokes at one
height (the benchmark's roll and the tests').
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

__all__ = ["DoughParameters", "DoughModel", "RollResult", "DoughError", "Stroke", "Outline"]


EXTRUDE_WINDOW = 24  #: columns an extrusion looks past where the lanes' edges were last time


class DoughError(ValueError):
    """Parameters or a roll that the model cannot take (named in the message)."""


@dataclass(frozen=True)
class DoughParameters:
    """The dough's material and grid (the knowledge base's numbers, issue #9).

    ``cell`` [m] the grid's spacing; ``extent`` [m] the side of the square grid around the
    dough's centre; ``springback`` the fraction of a press that comes back (0-1);
    ``side_spread`` the fraction of the displaced volume that goes to the neighbouring lanes
    (0-1); ``edge_height`` [m] the height below which a cell is past a lane's edge;
    ``flow_stress`` [Pa] the dough's resistance to being pressed."""

    cell: float = 0.002
    extent: float = 0.5
    springback: float = 0.15
    side_spread: float = 0.15
    edge_height: float = 0.001
    flow_stress: float = 2.0e4

    def __post_init__(self) -> None:
        problems = []
        if not 0.0 < self.cell <= 0.02:
            problems.append(f"cell must be in (0, 0.02] m, got {self.cell!r}")
        if not self.extent > 0 or not self.extent / max(self.cell, 1e-9) <= 2000:
            problems.append(f"extent must be positive and at most 2000 cells, got {self.extent!r}")
        if not 0.0 <= self.springback < 1.0:
            problems.append(f"springback must be in [0, 1), got {self.springback!r}")
        if not 0.0 <= self.side_spread <= 1.0:
            problems.append(f"side_spread must be in [0, 1], got {self.side_spread!r}")
        if not self.edge_height > 0:
            problems.append(f"edge_height must be positive, got {self.edge_height!r}")
        if not self.flow_stress >= 0:
            problems.append(f"flow_stress must be >= 0, got {self.flow_stress!r}")
        if problems:
            raise DoughError("; ".join(problems))


class RollResult(NamedTuple):
    """One roll: the volume the pin displaced [m³], the steps it took, and the model's
    force along the pin's normal over the steps that pressed [N]: mean and peak."""

    displaced_m3: float
    steps: int
    mean_force_n: float
    peak_force_n: float


class Outline(NamedTuple):
    """The dough's true shape (:meth:`DoughModel.outline`): the fitted ellipse's centre (x, y)
    [m] in the dough's frame, its axes [m], the major axis' angle [rad, (-pi/2, pi/2]], the
    minor over the major axis, and the mean and largest thickness [m] over the outline."""

    centre: np.ndarray
    major: float
    minor: float
    orientation: float
    circularity: float
    mean_thickness: float
    max_thickness: float


def _grid(params: DoughParameters) -> tuple[np.ndarray, np.ndarray]:
    """The cell centres x, y (n x n) of the square grid around the dough's origin."""
    n = int(round(params.extent / params.cell))
    c = (np.arange(n) - (n - 1) / 2.0) * params.cell
    return np.meshgrid(c, c)


class DoughModel:
    """The height field ``h`` (n x n, [m]) of a dough centred on the grid (module docstring).

    Cell (i, j) is centred at x = (j - (n - 1) / 2) cell, y = (i - (n - 1) / 2) cell in the
    dough's own frame (its origin at the centre of the initial outline, on the table)."""

    def __init__(self, heights: np.ndarray, params: DoughParameters = DoughParameters()):
        h = np.array(heights, dtype=float)
        n = int(round(params.extent / params.cell))
        if h.shape != (n, n):
            raise DoughError(f"heights must be {n} x {n} (extent / cell), got {h.shape}")
        if not np.all(np.isfinite(h)) or np.any(h < 0):
            raise DoughError("heights must be finite and non-negative")
        self.params, self.h = params, h
        self.x, self.y = _grid(params)

    @classmethod
    def ellipse(cls, major: float, minor: float, thickness: float, params: DoughParameters = DoughParameters(),
                yaw: float = 0.0) -> "DoughModel":
        """An elliptical dough, ``major`` x ``minor`` [m] across (the major axis at ``yaw``),
        ``thickness`` [m] at the middle, with a flat top and a rounded edge:
        h = thickness sqrt(1 - r^6), r the elliptical radius."""
        if not (0 < minor <= major and thickness > 0):
            raise DoughError(f"need 0 < minor <= major and thickness > 0, got {major}, {minor}, {thickness}")
        if major >= params.extent:
            raise DoughError(f"a {major} m dough does not fit the {params.extent} m grid")
        x, y = _grid(params)
        ca, sa = math.cos(yaw), math.sin(yaw)
        u, v = ca * x + sa * y, -sa * x + ca * y
        r2 = (u / (major / 2.0)) ** 2 + (v / (minor / 2.0)) ** 2
        h = np.where(r2 < 1.0, thickness * np.sqrt(np.clip(1.0 - r2 ** 3, 0.0, 1.0)), 0.0)
        return cls(h, params)

    @classmethod
    def from_kb(cls, kb, obj: str = "dough") -> "DoughModel":
        """The dough ``obj`` of the knowledge base at its start: ``rh:initialShape``
        ("ellipse"), ``rh:initialMajorAxis``, ``rh:initialMinorAxis``, ``rh:initialThickness``
        and the material (``rh:cellSize``, ``rh:springback``, ``rh:sideSpread``,
        ``rh:flowStress``); the grid is 2.5 times the major axis across.  DoughError names
        the missing or bad fact."""
        from sim.model_reader import ModelReader

        name = obj[3:] if obj.startswith("rh:") else obj
        r = ModelReader(getattr(kb, "graph", kb), name, "Dough", "dough", DoughError, kb=kb)
        shape = r.text(r.iri, "initialShape")
        if shape != "ellipse":
            r.fail(f"rh:{name}'s rh:initialShape is {shape!r}; the height field starts from an ellipse")
        major, minor = r.number(r.iri, "initialMajorAxis"), r.number(r.iri, "initialMinorAxis")
        d = DoughParameters()
        params = DoughParameters(cell=r.number(r.iri, "cellSize", d.cell), extent=round(2.5 * major, 6),
                                 springback=r.number(r.iri, "springback", d.springback),
                                 side_spread=r.number(r.iri, "sideSpread", d.side_spread),
                                 flow_stress=r.number(r.iri, "flowStress", d.flow_stress))
        return cls.ellipse(major, minor, r.number(r.iri, "initialThickness"), params)

    @property
    def volume(self) -> float:
        """[m³]"""
        return float(self.h.sum() * self.params.cell ** 2)

    def outline(self, threshold: float = 0.001) -> Outline:
        """The true shape: the ellipse fitted to the outline of the cells higher than
        ``threshold`` [m] (as the camera's outline is fitted, ``perception.dough_vision``),
        in the dough's frame, with the mean and largest height over them.  DoughError when
        no cell is that high."""
        import cv2

        from perception.dough_vision import fit_outline

        mask = (self.h > threshold).astype(np.uint8)
        contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        if not contours:
            raise DoughError(f"no part of the dough is higher than {threshold} m")
        contour = max(contours, key=cv2.contourArea).reshape(-1, 2)
        if len(contour) < 5:
            raise DoughError("the dough is too small to fit an ellipse to")
        n, cell = self.h.shape[0], self.params.cell
        points = (contour.astype(float) - (n - 1) / 2.0) * cell  # (col, row) -> (x, y)
        fit = fit_outline(points, cell)
        inside = self.h[mask > 0]
        return Outline(fit.centre, fit.major, fit.minor, fit.orientation, fit.circularity,
                       float(inside.mean()), float(inside.max()))

    def roll(self, centre, theta: float, pin_height: float, *, pin_length: float = 0.30,
             pin_radius: float = 0.03) -> RollResult:
        """Roll along e_u = (cos theta, sin theta) through ``centre`` (x, y) [m] with the
        pin's bottom at ``pin_height`` [m]: a stroke to +u, then one to -u, each until no
        dough ahead of the pin is above it."""
        if not pin_height > 0:
            raise DoughError(f"pin height must be positive, got {pin_height}")
        displaced, steps, forces = 0.0, 0, []
        for direction in (theta, theta + math.pi):
            stroke = Stroke(self, centre, direction, pin_length=pin_length, pin_radius=pin_radius)
            while stroke.dough_ahead(pin_height):
                force = stroke.force(stroke.front, pin_height)
                pressed = stroke.press_strip(pin_height)
                steps += 1
                if steps > 4 * len(stroke.us) + 10:  # cannot happen: every step advances the pin a cell
                    raise DoughError("a stroke did not end")
                displaced += pressed
                if force > 0.0:
                    forces.append(force)
        return RollResult(displaced, steps, float(np.mean(forces)) if forces else 0.0,
                          float(np.max(forces)) if forces else 0.0)


class Stroke:
    """One stroke of a pin over a dough (module docstring): the pin's axis across e_u =
    (cos theta, sin theta), its centre starting at ``origin`` (x, y) in the dough's frame.
    The lanes and the order of the cells along the roll are fixed when the stroke starts.

    :meth:`press_strip` presses the strip at the pin's ``front`` and advances it a cell;
    :meth:`advance` presses every strip up to where the pin is now (a pin that a robot
    moves); :meth:`force` is the dough's resistance at a position, before it is pressed."""

    def __init__(self, model: "DoughModel", origin, theta: float, *, pin_length: float = 0.30,
                 pin_radius: float = 0.03):
        if not (pin_length > 0 and pin_radius > 0):
            raise DoughError(f"pin length and radius must be positive, got {pin_length}, {pin_radius}")
        cx, cy = (float(v) for v in origin)
        if not (math.isfinite(cx) and math.isfinite(cy) and math.isfinite(theta)):
            raise DoughError("origin and theta must be finite")
        self.model, self.origin, self.theta, self.radius = model, (cx, cy), float(theta), float(pin_radius)
        p = model.params
        cell = p.cell
        dx, dy = model.x - cx, model.y - cy
        u = math.cos(theta) * dx + math.sin(theta) * dy
        w = -math.sin(theta) * dx + math.cos(theta) * dy
        lane = np.floor(w / cell + 0.5).astype(np.int64)  # (rint rounds half-integers to even)
        half = int(math.floor(pin_length / 2.0 / cell))
        uf, lf = u.reshape(-1), lane.reshape(-1)
        ahead = (np.abs(lf) <= half) & (uf > -cell / 2.0)
        idx = np.flatnonzero(ahead)
        order = np.argsort(uf[idx], kind="stable")
        self.idx, self.us = idx[order], uf[idx[order]]
        self.lanes = lf[self.idx]
        self.lo_lane = int(self.lanes.min()) if len(self.lanes) else 0
        self.n_lanes = (int(self.lanes.max()) - self.lo_lane + 1) if len(self.lanes) else 0
        # the cells ahead lane by lane, in order along the roll: (lanes x longest lane),
        # padded with a sentinel index (one past the grid) and u = inf
        order = np.lexsort((self.us, self.lanes))
        lane_of = self.lanes[order] - self.lo_lane
        counts = np.bincount(lane_of, minlength=self.n_lanes)
        width = int(counts.max()) if len(counts) else 0
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]]) if len(counts) else np.zeros(0, int)
        position = np.arange(len(order)) - np.repeat(starts, counts)
        self._sentinel = model.h.size
        self.lane_cells = np.full((self.n_lanes, width), self._sentinel, dtype=np.int64)
        self.lane_u = np.full((self.n_lanes, width), np.inf)
        self.lane_cells[lane_of, position] = self.idx[order]
        self.lane_u[lane_of, position] = self.us[order]
        # column m is behind the pin once this is: every lane's m-th cell is (sorted)
        finite = np.where(np.isfinite(self.lane_u), self.lane_u, -np.inf)
        self._column_reach = np.maximum.accumulate(finite.max(axis=0)) if width else np.zeros(0)
        self.front = 0.0  # [m] along e_u: the centre of the next strip to press
        self._last_z: float | None = None  # the height the last strip was pressed at
        # per lane, the column of its edge at the last extrusion (-1: not yet known): the next
        # extrusion looks that far ahead and a little more first (Stroke._extrude)
        self._edge_hint = np.full(self.n_lanes, -1, dtype=np.int64)

    def _strip(self, lo: float, hi: float) -> tuple[int, int]:
        return tuple(int(i) for i in np.searchsorted(self.us, [lo, hi], side="right"))

    def dough_ahead(self, z: float) -> bool:
        """Whether some dough at or ahead of the front is above height ``z``."""
        i0 = self._strip(self.front - self.model.params.cell / 2.0, math.inf)[0]
        return bool(np.any(self.model.h.reshape(-1)[self.idx[i0:]] > z + 1e-12))

    def _heights(self, i0: int, i1: int, z: float, slope: float) -> np.ndarray:
        """The pin's bottom over the cells i0:i1 of the stroke: ``z`` [m] over the stroke's
        line, rising ``slope`` [m/m] along the pin (a pin that is not quite level), never
        below the table."""
        if slope == 0.0:
            return np.full(i1 - i0, max(z, 0.0))
        return np.maximum(z + slope * self.lanes[i0:i1] * self.model.params.cell, 0.0)  # the table stops it

    def force(self, s: float, z: float, slope: float = 0.0) -> float:
        """The dough's resistance [N] to the pin at ``s`` along the roll with its bottom at
        ``z`` (rising ``slope`` along the pin): Σ_k sigma_y cell sqrt(R dh_k), dh_k the
        deepest part of lane k above the pin under it and a strip ahead (module docstring)."""
        return self.force_and_centre(s, z, slope)[0]

    def force_and_centre(self, s: float, z: float, slope: float = 0.0) -> tuple[float, float]:
        """:meth:`force` and where along the pin it acts [m, w from the stroke's line]: the
        lanes' forces' centre (a pin that is not level is pushed harder at its lower end)."""
        p = self.model.params
        i0, i1 = self._strip(s - p.cell / 2.0, s + 1.5 * p.cell)
        if i1 <= i0:
            return 0.0, 0.0
        dh = np.maximum(self.model.h.reshape(-1)[self.idx[i0:i1]] - self._heights(i0, i1, z, slope), 0.0)
        if not dh.any():
            return 0.0, 0.0
        deepest = np.zeros(self.n_lanes)
        np.maximum.at(deepest, self.lanes[i0:i1] - self.lo_lane, dh)
        per_lane = p.flow_stress * p.cell * np.sqrt(self.radius * deepest)
        total = float(per_lane.sum())
        w = (np.arange(self.n_lanes) + self.lo_lane) * p.cell
        return total, float(per_lane @ w / total)

    def advance(self, s: float, z: float, slope: float = 0.0) -> float:
        """Press every strip from the front up to ``s`` [m] with the pin's bottom at ``z``
        (rising ``slope`` along the pin), and the last strip pressed again if the pin has
        come down lower over it (a pin that sinks where it stands); the volume displaced [m³]."""
        total = 0.0
        if self._last_z is not None and z < self._last_z - 1e-5 and self.front - self.model.params.cell <= s + 1e-12:
            self.front -= self.model.params.cell
            total += self.press_strip(z, slope)
        while self.front <= s + 1e-12:
            total += self.press_strip(z, slope)
        return total

    def press_strip(self, z: float, slope: float = 0.0) -> float:
        """Press the strip at the front down to ``z`` (springing back), put the displaced
        volume ahead, advance the front a cell; the volume displaced [m³]."""
        p = self.model.params
        cell, area, half_cell = p.cell, p.cell ** 2, p.cell / 2.0
        flat = self.model.h.reshape(-1)  # a view: the presses write through
        s = self.front
        i0, i1 = self._strip(s - half_cell, s + half_cell)
        self.front = s + cell
        self._last_z = z
        cells = self.idx[i0:i1]
        pressed = np.maximum(flat[cells] - self._heights(i0, i1, z, slope), 0.0) * (1.0 - p.springback)
        if not pressed.any():
            return 0.0
        flat[cells] -= pressed
        n_lanes = self.n_lanes
        k = self.lanes[i0:i1] - self.lo_lane
        dv = np.bincount(k, weights=pressed * area, minlength=n_lanes)
        total = float(dv.sum())
        # the displaced volume by lane: (1 - q) stays, q / 2 to each neighbour
        share = (1.0 - p.side_spread) * dv
        share[1:] += 0.5 * p.side_spread * dv[:-1]
        share[:-1] += 0.5 * p.side_spread * dv[1:]
        share[0] += 0.5 * p.side_spread * dv[0]     # the outermost lanes keep the
        share[-1] += 0.5 * p.side_spread * dv[-1]   # share that has no lane beyond
        # the extruded material is as thick as the pin leaves the lane's strip (a lane that
        # only gets its neighbours' share: as thick as the thicker neighbour's)
        level = np.zeros(n_lanes)
        np.maximum.at(level, k, np.where(pressed > 0, flat[cells], 0.0))
        beside = np.maximum(np.concatenate([[0.0], level[:-1]]), np.concatenate([level[1:], [0.0]]))
        try:
            self._extrude(share, self.front - half_cell, np.where(level > 0, level, beside))
        except DoughError:
            flat[cells] += pressed  # nothing taken that could not be put back
            self.front = s
            raise
        return total

    def _extrude(self, share: np.ndarray, behind: float, thickness: np.ndarray) -> None:
        """Put each lane's ``share`` [m³] at its edge ahead of ``behind`` [m along the roll]
        (module docstring): from the lane's first empty cell on (and the one before it, if
        thinner), cells are filled up to the lane's ``thickness`` [m] (what the pin left of
        its strip), one after the other.

        The lanes' edges move on as the pin does, so the columns from the pin to a little
        past where they were last time (``EXTRUDE_WINDOW``) are looked at first; only when
        an edge or the fill does not lie within them is the rest of the lane looked at (the
        same cells filled, the same result, at a fraction of the cost)."""
        lanes = np.flatnonzero(share > 0.0)
        if not len(lanes):
            return
        col0 = int(np.searchsorted(self._column_reach, behind, side="right"))  # the columns behind: left out
        width = self.lane_cells.shape[1]
        if col0 >= width:
            raise DoughError("the dough was rolled off the grid: a larger extent is needed")
        hint = self._edge_hint[lanes]
        if hint.min() >= 0:
            end = min(width, max(int(hint.max()), col0) + EXTRUDE_WINDOW)
            if end < width and self._fill(lanes, share, behind, thickness, col0, end, window=True):
                return
        self._fill(lanes, share, behind, thickness, col0, width, window=False)

    def _fill(self, lanes: np.ndarray, share: np.ndarray, behind: float, thickness: np.ndarray,
              col0: int, end: int, *, window: bool) -> bool:
        """:meth:`_extrude` over the columns ``col0:end``; False (nothing changed) when, in a
        ``window``, a lane's edge or its fill does not lie within them."""
        p = self.model.params
        area = p.cell ** 2
        flat = self.model.h.reshape(-1)
        cells, u = self.lane_cells[lanes, col0:end], self.lane_u[lanes, col0:end]
        padding = cells == self._sentinel
        h = np.where(padding, 0.0, flat[np.where(padding, 0, cells)])
        level = np.maximum(thickness[lanes], p.edge_height)[:, None]
        ahead = u > behind
        m = np.arange(cells.shape[1])[None, :]
        # fill from the lane's edge (its first empty cell ahead), topping up the cell before it
        # when that one is thinner than the level (the partly filled last cell of an earlier press)
        empty = ahead & (h < p.edge_height)
        rows = np.arange(len(lanes))
        edge = np.argmax(empty, axis=1)
        room = empty[rows, edge] & ~padding[rows, edge]
        if not room.all():
            if window:
                return False
            # a lane with no room ahead on the grid (a short one at the grid's corner): the
            # nearest lane that has room takes its share
            if not room.any():
                raise DoughError("the dough was rolled off the grid: a larger extent is needed")
            share = share.copy()
            for j in np.flatnonzero(~room):
                target = lanes[room][np.argmin(np.abs(lanes[room] - lanes[j]))]
                share[target] += share[lanes[j]]
                share[lanes[j]] = 0.0
            self._extrude(share, behind, thickness)
            return True
        before_edge = np.maximum(edge - 1, 0)
        partial = (edge > 0) & ahead[rows, before_edge] & (h[rows, before_edge] < level[:, 0])
        start = np.where(partial, before_edge, edge)
        need = np.where(ahead & (m >= start[:, None]) & ~padding, np.maximum(level - h, 0.0), 0.0)
        columns = share[lanes] / area  # [m] of column height to place, per lane
        before = np.cumsum(need, axis=1) - need
        fill = np.clip(columns[:, None] - before, 0.0, need)
        placed = fill.sum(axis=1)
        if np.any(placed < columns * (1.0 - 1e-9)):
            if window:
                return False
            raise DoughError("the dough was rolled off the grid: a larger extent is needed")
        # round-off: the last cell that got some takes the difference, so the volume is exact
        last = cells.shape[1] - 1 - np.argmax((fill > 0)[:, ::-1], axis=1)
        fill[rows, last] += columns - placed
        mask = fill > 0
        np.add.at(flat, cells[mask], fill[mask])
        self._edge_hint[lanes] = col0 + edge
        return True
