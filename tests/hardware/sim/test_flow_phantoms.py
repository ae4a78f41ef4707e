"""Flow profiles and vessel phantoms: Poiseuille shape, flux conservation, walls, contact."""

from __future__ import annotations

import numpy as np
import pytest

from hardware.sim.flow import NoFlow, PoiseuilleChannel, UniformFlow
from hardware.sim.phantoms import PHANTOMS, bifurcation, straight


def test_uniform_and_no_flow() -> None:
    pts = np.zeros((3, 2))
    np.testing.assert_array_equal(UniformFlow((1.0, -2.0)).velocity(pts), [[1.0, -2.0]] * 3)
    np.testing.assert_array_equal(NoFlow().velocity(pts), np.zeros((3, 2)))


def test_poiseuille_profile_mean_and_peak() -> None:
    flow = PoiseuilleChannel(origin=(0.0, 100.0), direction=0.0, half_width=50.0, mean_speed=2.0)
    y = np.linspace(50.0, 150.0, 2001)
    u = flow.velocity(np.stack([np.zeros_like(y), y], axis=1))
    assert u[:, 1] == pytest.approx(0.0)
    assert u[:, 0].max() == pytest.approx(3.0)  # 1.5 × mean on the axis
    assert u[[0, -1], 0] == pytest.approx(0.0, abs=1e-9)  # no slip at the walls
    assert np.trapezoid(u[:, 0], y) / 100.0 == pytest.approx(2.0, rel=1e-4)
    assert not flow.velocity(np.array([[0.0, 200.0]])).any()


@pytest.mark.parametrize("name", sorted(PHANTOMS))
def test_phantoms_have_lumen_wall_and_along_vessel_flow(name: str) -> None:
    ph = PHANTOMS[name]()
    w, h = ph.size
    assert ph.lumen.shape == ph.wall.shape == (h, w)
    assert ph.lumen.dtype == ph.wall.dtype == np.uint8
    assert 0.1 < (ph.lumen > 0).mean() < 0.6 and (ph.wall > 0).any()
    assert not np.any((ph.lumen > 0) & (ph.wall > 0))
    u = ph.flow(2.0).velocity(ph.samples[::50])
    along = np.einsum("kd,kd->k", u, ph.tangents[::50])
    assert np.all(along > 0)  # on the centreline the flow follows the vessel direction
    np.testing.assert_allclose(np.linalg.norm(u, axis=1), along, rtol=1e-9)


def test_bifurcation_conserves_flux() -> None:
    ph = bifurcation()
    parent, daughter = ph.branches[0], ph.branches[1]
    # 2D flux = ū · width; two daughters carry the parent's flux.
    flux_parent = parent.relative_speed * 2 * parent.half_width
    flux_daughters = 2 * daughter.relative_speed * 2 * daughter.half_width
    assert flux_daughters == pytest.approx(flux_parent)


def test_open_ends_are_not_walls_and_contact_keeps_discs_inside() -> None:
    ph = straight()
    w, h = ph.size
    assert ph.contact.distance(np.array([[0.0, h / 2]]))[0] > 100.0  # inlet is open
    pos = np.array([[w / 2, h / 2 - 108.0], [w / 2, h / 2]])
    vel = np.array([[0.0, -3.0], [0.0, -3.0]])
    n = ph.contact.resolve(pos, vel, np.array([10.0, 10.0]), bounce=True)
    assert n == 1
    assert ph.contact.distance(pos)[0] >= 10.0 - 1.0
    assert vel[0, 1] == pytest.approx(3.0, abs=0.2) and vel[1, 1] == -3.0
