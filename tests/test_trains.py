"""Built-in trains: geometry and data against the standard and the paper."""

import numpy as np
import pytest

import vbi_mc as vm
from vbi_mc.units import G

# EN 1991-2 Table E.1 (N coaches, D coach length, d bogie axle spacing, P kN), written out here
HSLM_TABLE = {"A1": (18, 18.0, 2.0, 170), "A2": (17, 19.0, 3.5, 200), "A4": (15, 21.0, 3.0, 190),
              "A10": (11, 27.0, 2.0, 210)}


@pytest.mark.parametrize("name", sorted(HSLM_TABLE))
def test_hslm_geometry(name):
    n, coach, d, p = HSLM_TABLE[name]
    train = vm.trains.hslm(name)
    assert train.n_axles == 14 + 2 * n
    np.testing.assert_allclose(train.static_loads, p * 1e3)
    x = train.axle_positions
    np.testing.assert_allclose(x[:6], [0.0, 3.0, 14.0, 17.0, 20.525, 20.525 + d])
    # articulated bogies D apart, axles d apart within a bogie
    centres = 0.5 * (x[6:6 + 2 * (n + 1):2] + x[7:7 + 2 * (n + 1):2])
    np.testing.assert_allclose(np.diff(centres), coach)
    np.testing.assert_allclose(x[7:7 + 2 * (n + 1):2] - x[6:6 + 2 * (n + 1):2], d)
    # the rear mirrors the front
    np.testing.assert_allclose(x[-1] - x[::-1][:6], x[:6], atol=1e-9)


def test_hslm_unknown_name():
    with pytest.raises(ValueError, match="A1"):
        vm.trains.hslm("B3")


def test_ktx_formation():
    train = vm.trains.ktx(15)
    veh = train.vehicle
    kinds = [b.kind for b in veh.bogies]
    assert kinds.count("motor") == 4
    assert kinds.count("trailer motor") == 2
    assert kinds.count("carrying") == 14
    assert len(veh.bodies) == 17
    # neighbouring passenger cars share a bogie; the power cars do not
    for a, b in zip(veh.bodies[1:-2], veh.bodies[2:-1], strict=True):
        assert a.rear == b.front
    assert veh.bodies[0].rear != veh.bodies[1].front
    masses = sorted({round(b.mass) for b in veh.bodies})
    assert masses == [22560, 38770, 51152]
    # the rake's bogies are 18.7 m apart
    rake = [b.position for b in veh.bogies if b.kind != "motor"]
    np.testing.assert_allclose(np.diff(rake), 18.7)
    # Table 3 in SI: 255,100 kgf/m per axle under the power cars
    assert veh.bogies[0].primary_stiffness == pytest.approx(255100 * G)
    assert veh.bogies[0].mass == pytest.approx(7057 - 4096)


COACH = dict(body_mass=40e3, body_pitch_inertia=2.0e6, bogie_spacing=19.0, wheelbase=2.5,
             bogie_mass=2.5e3, bogie_pitch_inertia=2.0e3, unsprung_mass=1.8e3,
             primary_stiffness=1.2e6, primary_damping=1.0e4, secondary_stiffness=0.4e6,
             secondary_damping=2.0e4, length=26.4)


def test_conventional_train_weighs_its_masses(tmp_path):
    train = vm.trains.conventional([COACH, COACH, COACH])
    per_coach = COACH["body_mass"] + 2 * COACH["bogie_mass"] + 4 * COACH["unsprung_mass"]
    assert train.weight == pytest.approx(3 * per_coach * G, rel=1e-12)
    assert train.n_axles == 12
    # symmetric coach: every axle carries a quarter of it
    np.testing.assert_allclose(train.static_loads, per_coach * G / 4, rtol=1e-12)
    spacing = np.diff(train.axle_positions)
    np.testing.assert_allclose(spacing[:3], [2.5, 19.0 - 2.5, 2.5])
    # the same train from TOML
    lines = ["[train]", 'kind = "conventional"', 'name = "three coaches"']
    for _ in range(3):
        lines.append("[[train.coach]]")
        lines += [f"{k} = {v}" for k, v in COACH.items()]
    path = tmp_path / "train.toml"
    path.write_text("\n".join(lines))
    again = vm.trains.from_toml(path)
    np.testing.assert_allclose(again.static_loads, train.static_loads)
    np.testing.assert_allclose(again.axle_positions, train.axle_positions)
    res = vm.simulate(vm.bridges.song_choi_3span(), vm.Passage(again, 160.0), duration=1.0)
    assert np.abs(res.deflection("A")).max() > 0


def test_bad_train_input(tmp_path):
    bad = dict(COACH, primary_stiffness=-1.0)
    with pytest.raises(ValueError, match="coaches\\[0\\].primary_stiffness"):
        vm.trains.conventional([bad])
    with pytest.raises(ValueError, match="unknown keys \\['mass'\\]"):
        vm.trains.conventional([dict(COACH, mass=1.0)])
    with pytest.raises(ValueError, match="axle_load"):
        vm.trains.ktx(15, axle_load="heavy")
    path = tmp_path / "t.toml"
    path.write_text('[train]\nkind = "maglev"\n')
    with pytest.raises(ValueError, match="kind = 'maglev'"):
        vm.trains.from_toml(path)
    with pytest.raises(ValueError, match="start at 0"):
        vm.trains.moving_forces([1.0, 1.0], [1.0, 2.0])
