"""The plastic dough model (sim/dough.py, issue #9): exact volume, a roll lengthens the dough
along the roll, springback, the model's force, and errors that name the parameter."""
from __future__ import annotations

import math

import numpy as np
import pytest

from sim.dough import DoughError, DoughModel, DoughParameters


def _extent(model: DoughModel, theta: float) -> tuple[float, float]:
    """The dough's length along e_u = (cos theta, sin theta) and across it (h > 1 mm)."""
    mask = model.h > 1e-3
    x, y = model.x[mask], model.y[mask]
    u = math.cos(theta) * x + math.sin(theta) * y
    w = -math.sin(theta) * x + math.cos(theta) * y
    return float(np.ptp(u)), float(np.ptp(w))


@pytest.mark.parametrize("theta", [math.pi / 2, math.radians(30.0)])
def test_rolls_conserve_the_volume_and_lengthen_the_dough_along_the_roll(theta):
    dough = DoughModel.ellipse(0.20, 0.10, 0.02, yaw=theta - math.pi / 2)  # the minor axis along the roll
    v0 = dough.volume
    along0, across0 = _extent(dough, theta)
    for k in range(3):
        result = dough.roll((0.0, 0.0), theta, 0.012 - 0.001 * k)
        assert result.displaced_m3 > 0 and result.steps > 10
        assert abs(dough.volume - v0) <= 1e-12 * v0
    along, across = _extent(dough, theta)
    assert along > along0 + 0.05, (along0, along)     # 0.10 m grew by more than 5 cm
    assert abs(across - across0) < 0.02, (across0, across)


def test_springback_leaves_part_of_the_press():
    flat = DoughModel.ellipse(0.12, 0.12, 0.02, DoughParameters(springback=0.0))
    springy = DoughModel.ellipse(0.12, 0.12, 0.02, DoughParameters(springback=0.3))
    for model in (flat, springy):
        model.roll((0.0, 0.0), 0.0, 0.010)
    centre = np.abs(flat.x) + np.abs(flat.y) < 0.01
    assert np.allclose(flat.h[centre], 0.010, atol=1e-9)  # pressed to the pin
    assert np.all(springy.h[centre] > 0.0105)              # 30 % of the 10 mm press came back


def test_the_force_grows_with_the_press_and_the_flow_stress():
    shallow = DoughModel.ellipse(0.20, 0.10, 0.02).roll((0.0, 0.0), 0.0, 0.016)
    deep = DoughModel.ellipse(0.20, 0.10, 0.02).roll((0.0, 0.0), 0.0, 0.010)
    assert 0 < shallow.mean_force_n < deep.mean_force_n <= deep.peak_force_n
    stiff = DoughModel.ellipse(0.20, 0.10, 0.02, DoughParameters(flow_stress=4.0e4)).roll((0.0, 0.0), 0.0, 0.010)
    assert stiff.mean_force_n == pytest.approx(2.0 * deep.mean_force_n, rel=1e-9)
    above = DoughModel.ellipse(0.20, 0.10, 0.02).roll((0.0, 0.0), 0.0, 0.03)  # the pin above the dough
    assert above.displaced_m3 == 0.0 and above.steps == 0 and above.peak_force_n == 0.0


def test_bad_parameters_and_rolls_are_named():
    with pytest.raises(DoughError) as err:
        DoughParameters(springback=1.0, side_spread=-0.1)
    assert "springback" in str(err.value) and "side_spread" in str(err.value)
    with pytest.raises(DoughError, match="does not fit"):
        DoughModel.ellipse(0.6, 0.3, 0.02)
    with pytest.raises(DoughError, match="pin height"):
        DoughModel.ellipse(0.2, 0.1, 0.02).roll((0.0, 0.0), 0.0, -0.01)
    with pytest.raises(DoughError, match="rolled off the grid"):
        DoughModel.ellipse(0.2, 0.1, 0.04, DoughParameters(extent=0.24)).roll((0.0, 0.0), 0.0, 0.004)


def test_the_shipped_dough_comes_from_the_knowledge_base():
    import rdflib

    from ontology.kb import RH, KnowledgeBase

    kb = KnowledgeBase.load(reason=False)
    dough = DoughModel.from_kb(kb, "dough")
    p = dough.params
    assert (p.cell, p.springback, p.side_spread, p.flow_stress) == (0.002, 0.15, 0.15, 10000.0)
    volume = float(kb.graph.value(RH.dough, RH.volume).toPython())
    assert dough.volume == pytest.approx(volume, rel=0.005)  # the KB's 264.4 cm3
    bare = rdflib.Graph()
    bare.add((RH.dough, rdflib.RDF.type, RH.Dough))
    bare.add((RH.dough, RH.initialShape, rdflib.Literal("ellipse")))
    with pytest.raises(DoughError, match="rh:dough has no rh:initialMajorAxis"):
        DoughModel.from_kb(bare, "dough")
    bare.set((RH.dough, RH.initialShape, rdflib.Literal("star")))
    with pytest.raises(DoughError, match="starts from an ellipse"):
        DoughModel.from_kb(bare, "dough")


def test_a_pin_that_a_robot_moves_presses_as_it_goes_and_sinks_where_it_stands():
    """Stroke.advance: the strips the pin's centre has passed are pressed at its height of
    the moment; a pin that comes down lower where it stands presses its strip again; the
    volume stays exact, and the extruded dough is as thick as the pin leaves it (no bow
    wave higher than the dough)."""
    from sim.dough import Stroke

    dough = DoughModel.ellipse(0.20, 0.10, 0.02, yaw=math.pi / 2)  # the minor axis along x
    v0 = dough.volume
    stroke = Stroke(dough, (0.0, 0.0), 0.0)
    stroke.advance(0.0, 0.016)
    before = dough.h.copy()
    stroke.advance(0.0, 0.014)  # sinks where it stands: its strip again, nothing ahead
    centre = np.abs(dough.x) < 0.001
    assert np.all(dough.h[centre & (np.abs(dough.y) < 0.03)] < before[centre & (np.abs(dough.y) < 0.03)])
    force = stroke.force(0.0, 0.012)
    assert force > 0 and stroke.force(0.0, 0.03) == 0.0
    for s in np.arange(0.0, 0.12, 0.0005):  # a robot's 0.5 mm steps
        stroke.advance(float(s), 0.012)
    assert abs(dough.volume - v0) <= 1e-12 * v0
    assert dough.h.max() <= 0.02 + 1e-12  # no bow wave over the dough's own thickness
    ahead = dough.x > 0.01
    assert dough.h[ahead].max() <= 0.012 * 1.15 + 0.003  # the rolled part: about the pin's gap + springback
    along, _ = _extent(dough, 0.0)
    assert along > 0.115  # 0.10 m across, its rolled half 1.5 cm longer at least


def test_a_pin_that_is_not_level_presses_its_lower_end_harder():
    from sim.dough import Stroke

    dough = DoughModel.ellipse(0.20, 0.20, 0.02)
    stroke = Stroke(dough, (0.0, 0.0), 0.0)
    force, centre = stroke.force_and_centre(0.0, 0.014, slope=0.02)  # lower at -w: rising along +w
    assert force > 0 and centre < -0.005
    level, middle = stroke.force_and_centre(0.0, 0.014)
    assert abs(middle) < 0.002


def test_the_true_outline_is_the_height_fields_ellipse():
    dough = DoughModel.ellipse(0.20, 0.10, 0.02, yaw=0.5)
    o = dough.outline()
    assert o.major == pytest.approx(0.20, abs=0.003) and o.minor == pytest.approx(0.10, abs=0.003)
    assert o.orientation == pytest.approx(0.5, abs=0.02) and o.circularity == pytest.approx(0.5, abs=0.02)
    assert o.max_thickness == pytest.approx(0.02, abs=1e-6)
    with pytest.raises(DoughError, match="no part"):
        DoughModel(np.zeros_like(dough.h)).outline()


def test_the_extrusion_looks_at_a_window_first_and_fills_what_the_whole_lane_would(monkeypatch):
    """Stroke._extrude looks a few columns past the lanes' last edges before the whole lane:
    the same dough comes out of five rolls either way, volume and all."""
    import sim.dough as dough_module

    def five_rolls() -> np.ndarray:
        d = DoughModel.ellipse(0.20, 0.10, 0.02, yaw=0.7)
        for k, z in enumerate((0.012, 0.011, 0.010, 0.009, 0.008)):
            d.roll((0.0, 0.0), 0.7 + (math.pi / 2 if k % 2 == 0 else 0.0), z)
        return d.h.copy()

    windowed = five_rolls()
    monkeypatch.setattr(dough_module, "EXTRUDE_WINDOW", 10 ** 6)  # always the whole lane
    whole = five_rolls()
    np.testing.assert_allclose(windowed, whole, rtol=0, atol=1e-15)
    assert windowed.sum() == pytest.approx(whole.sum(), rel=1e-13)
