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

and its lane's displaced volume dV_k = Σ (h - h') cell² goes ahead of the pin: a fraction
(1 - q) into lane k and q / 2 into each neighbouring lane (q = ``side_spread``), spread
evenly over the next ``band`` cells of that lane ahead of the pin (u in (s, s + band]),
as a column of dV / (n cell²) on each of the n cells (a lane of a rotated grid with no cell
centre in its band gives its share to the nearest lane that has one).  Every volume taken is put back, so
the total is conserved to round-off.  The displaced material is pressed again at the next
step and so is carried along the stroke, and beyond the dough's edge it lengthens the
dough: a roll makes the dough longer along the roll and a little wider.  A stroke ends when
no lane has dough above the pin ahead of it.

Force.  The pin meets the dough over a contact arc of length sqrt(R dh) for a press depth
dh (R the pin's radius, the roll-gap geometry of flat rolling), so the force along the pin's
normal is the dough's resistance ``flow_stress`` (Pa) over the contact area of each lane:

    F = Σ_k sigma_y cell sqrt(R dh_k)      (dh_k the deepest press in lane k at this step)

the force the robot's force sensing measures while rolling; its mean and peak over a roll
are in :class:`RollResult`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

__all__ = ["DoughParameters", "DoughModel", "RollResult", "DoughError"]


class DoughError(ValueError):
    """Parameters or a roll that the model cannot take (named in the message)."""


@dataclass(frozen=True)
class DoughParameters:
    """The dough's material and grid (the knowledge base's numbers, issue #9).

    ``cell`` [m] the grid's spacing; ``extent`` [m] the side of the square grid around the
    dough's centre; ``springback`` the fraction of a press that comes back (0-1);
    ``side_spread`` the fraction of the displaced volume that goes to the neighbouring lanes
    (0-1); ``band`` [m] how far ahead of the pin the displaced volume lands;
    ``flow_stress`` [Pa] the dough's resistance to being pressed."""

    cell: float = 0.002
    extent: float = 0.5
    springback: float = 0.15
    side_spread: float = 0.15
    band: float = 0.02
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
        if not self.band >= self.cell:
            problems.append(f"band must be at least one cell ({self.cell} m), got {self.band!r}")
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
                                 side_spread=r.number(r.iri, "sideSpread", d.side_spread), band=d.band,
                                 flow_stress=r.number(r.iri, "flowStress", d.flow_stress))
        return cls.ellipse(major, minor, r.number(r.iri, "initialThickness"), params)

    @property
    def volume(self) -> float:
        """[m³]"""
        return float(self.h.sum() * self.params.cell ** 2)

    def roll(self, centre, theta: float, pin_height: float, *, pin_length: float = 0.30,
             pin_radius: float = 0.03) -> RollResult:
        """Roll along e_u = (cos theta, sin theta) through ``centre`` (x, y) [m] with the
        pin's bottom at ``pin_height`` [m]: a stroke to +u, then one to -u."""
        if not (pin_height > 0 and pin_length > 0 and pin_radius > 0):
            raise DoughError(f"pin height, length and radius must be positive, got "
                             f"{pin_height}, {pin_length}, {pin_radius}")
        cx, cy = (float(v) for v in centre)
        if not (math.isfinite(cx) and math.isfinite(cy) and math.isfinite(theta)):
            raise DoughError("centre and theta must be finite")
        cell = self.params.cell
        dx, dy = self.x - cx, self.y - cy
        u = math.cos(theta) * dx + math.sin(theta) * dy
        w = -math.sin(theta) * dx + math.cos(theta) * dy
        lane = np.floor(w / cell + 0.5).astype(np.int64)  # (rint rounds half-integers to even)
        half = int(math.floor(pin_length / 2.0 / cell))
        under = np.abs(lane) <= half
        displaced, steps, forces = 0.0, 0, []
        for sign in (1.0, -1.0):
            dv, n, f = self._stroke(sign * u, lane, under, pin_height, pin_radius)
            displaced, steps = displaced + dv, steps + n
            forces += f
        return RollResult(displaced, steps, float(np.mean(forces)) if forces else 0.0,
                          float(np.max(forces)) if forces else 0.0)

    def _stroke(self, u: np.ndarray, lane: np.ndarray, under: np.ndarray, z: float,
                radius: float) -> tuple[float, int, list]:
        """One stroke along +u from u = 0 (the caller flips u for the other)."""
        p = self.params
        cell, area = p.cell, p.cell ** 2
        flat = self.h.reshape(-1)  # a view: the presses write through
        uf, lf = u.reshape(-1), lane.reshape(-1)
        ahead_of_centre = under.reshape(-1) & (uf > -cell / 2.0)
        idx = np.flatnonzero(ahead_of_centre)
        order = np.argsort(uf[idx], kind="stable")
        idx, us = idx[order], uf[idx[order]]
        lanes = lf[idx]
        lo_lane = int(lanes.min()) if len(lanes) else 0
        n_lanes = (int(lanes.max()) - lo_lane + 1) if len(lanes) else 0
        band_cells = max(1, int(round(p.band / cell)))
        half_cell = cell / 2.0
        displaced, steps, forces = 0.0, 0, []
        s = 0.0
        while True:
            i0, i1 = np.searchsorted(us, [s - half_cell, s + half_cell], side="right")
            cells = idx[i0:i1]
            excess = np.maximum(flat[cells] - z, 0.0)
            # the stroke ends when nothing ahead of the pin is above it (checked only when
            # this strip has nothing to press: a gap, or the end)
            if not excess.any() and not np.any(flat[idx[i0:]] > z + 1e-12):
                break
            steps += 1
            if steps > len(us) + 10:  # cannot happen: every step advances the pin a cell
                raise DoughError("a stroke did not end")
            pressed = excess * (1.0 - p.springback)
            flat[cells] -= pressed
            k = lanes[i0:i1] - lo_lane
            dv = np.bincount(k, weights=pressed * area, minlength=n_lanes)
            deepest = np.zeros(n_lanes)
            np.maximum.at(deepest, k, pressed)
            if deepest.any():
                forces.append(float(np.sum(p.flow_stress * cell * np.sqrt(radius * deepest))))
            total = float(dv.sum())
            s += cell
            if total <= 0.0:
                continue
            displaced += total
            # the displaced volume by lane: (1 - q) stays, q / 2 to each neighbour
            share = (1.0 - p.side_spread) * dv
            share[1:] += 0.5 * p.side_spread * dv[:-1]
            share[:-1] += 0.5 * p.side_spread * dv[1:]
            share[0] += 0.5 * p.side_spread * dv[0]     # the outermost lanes keep the
            share[-1] += 0.5 * p.side_spread * dv[-1]   # share that has no lane beyond
            j0, j1 = np.searchsorted(us, [s - half_cell, s - half_cell + band_cells * cell], side="right")
            targets, tk = idx[j0:j1], lanes[j0:j1] - lo_lane
            count = np.bincount(tk, minlength=n_lanes)
            missing = np.flatnonzero((share > 0) & (count == 0))
            if len(missing):
                if j1 >= len(us):
                    raise DoughError("the dough was rolled off the grid: a larger extent is needed")
                # a lane with no cell centre in its band (a rotated grid): the nearest lane takes it
                has = np.flatnonzero(count > 0)
                for m in missing:
                    share[has[np.argmin(np.abs(has - m))]] += share[m]
                    share[m] = 0.0
            flat[targets] += share[tk] / np.maximum(count[tk], 1) / area
        return displaced, steps, forces
