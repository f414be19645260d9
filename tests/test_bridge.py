"""Bridge model: modal analysis against closed forms, the built-in bridge, input validation."""

import math

import numpy as np
import pytest

import vbi_mc as vm

E, NU, RHO = 3.5e10, 0.2, 2500.0
SECTION = vm.Section(area=10.0, inertia=10.0, torsion_constant=130.0)


def bending(bridge, n):
    m = bridge.modes()
    return np.array([f for f, k in zip(m.frequencies, m.kinds, strict=True)
                     if k == "bending"][:n])


def torsion(bridge, n):
    m = bridge.modes()
    return np.array([f for f, k in zip(m.frequencies, m.kinds, strict=True)
                     if k == "torsion"][:n])


def test_simply_supported_frequencies_match_closed_form():
    # 20 Hermite elements give the third bending mode to ~1e-5 and the linear torsion element
    # over-estimates the first torsion mode by about (π/20)²/24 = 0.1 %; the tolerances
    # (0.5 % and 1 %) are those of the issue, with room for neither to be hidden.
    span = 25.0
    bridge = vm.Bridge.uniform(span, SECTION, E, NU, RHO, elements_per_span=20)
    m = RHO * SECTION.area
    exact = [(j * math.pi / span) ** 2 * math.sqrt(E * SECTION.inertia / m) / (2 * math.pi)
             for j in (1, 2, 3)]
    np.testing.assert_allclose(bending(bridge, 3), exact, rtol=5e-3)
    g = E / (2 * (1 + NU))
    f_t = 1 / (2 * span) * math.sqrt(g * SECTION.torsion_constant / (RHO * SECTION.polar_inertia))
    assert torsion(bridge, 1)[0] == pytest.approx(f_t, rel=1e-2)


def test_mode_kinds_are_pure():
    bridge = vm.Bridge.uniform([20.0, 30.0], SECTION, E, NU, RHO, elements_per_span=10)
    m = bridge.modes(12)
    frac = m.torsion_fraction
    assert np.all((frac < 1e-9) | (frac > 1 - 1e-9))
    assert set(m.kinds) == {"bending", "torsion"}
    # mass normalisation
    mass = bridge.mass
    np.testing.assert_allclose(m.shapes.T @ mass @ m.shapes, np.eye(12), atol=1e-9)


def test_three_equal_spans_frequency_ratios():
    # classical ratios of a three-span continuous beam pinned at every support
    bridge = vm.Bridge.uniform([25.0] * 3, SECTION, E, NU, RHO, elements_per_span=20)
    f = bending(bridge, 3)
    assert f[1] / f[0] == pytest.approx(1.2815, rel=5e-3)
    assert f[2] / f[0] == pytest.approx(1.8713, rel=5e-3)
    # and f1 equals the simply supported span's
    f_ss = math.pi / (2 * 25.0**2) * math.sqrt(E * SECTION.inertia / (RHO * SECTION.area))
    assert f[0] == pytest.approx(f_ss, rel=5e-3)


def test_rayleigh_damping_is_exact_at_the_first_bending_and_torsion_modes():
    bridge = vm.Bridge.uniform(25.0, SECTION, E, NU, RHO, damping_ratio=0.05)
    m = bridge.modes()
    ratios = bridge.modal_damping_ratios()
    i_b = m.kinds.index("bending")
    i_t = m.kinds.index("torsion")
    assert ratios[i_b] == pytest.approx(0.05, rel=1e-10)
    assert ratios[i_t] == pytest.approx(0.05, rel=1e-10)
    chosen = vm.Bridge.uniform(25.0, SECTION, E, NU, RHO, damping_ratio=0.02,
                               damping_frequencies=(3.0, 40.0))
    a, b = chosen.rayleigh_coefficients
    for f in (3.0, 40.0):
        w = 2 * math.pi * f
        assert a / (2 * w) + b * w / 2 == pytest.approx(0.02, rel=1e-12)


def test_song_choi_first_frequency_near_paper():
    bridge = vm.bridges.song_choi_3span()
    assert bridge.length == pytest.approx(75.0, abs=1e-9)
    assert bridge.n_elements == 46
    assert bridge.tracks == (2.5, -2.5)
    assert bridge.points == {"A": 12.5, "B": 37.5, "C": 62.5}
    f1 = bridge.frequencies(1)[0]
    assert f1 == pytest.approx(6.8, rel=0.05)
    assert bridge.modes(1).kinds[0] == "bending"


def test_song_choi_is_symmetric():
    bridge = vm.bridges.song_choi_3span()
    np.testing.assert_allclose(bridge.element_lengths, bridge.element_lengths[::-1])
    assert bridge.sections == bridge.sections[::-1]
    # every support and output point sits on a node
    for x in (*bridge.support_positions, *bridge.points.values()):
        assert np.min(np.abs(bridge.nodes - x)) < 1e-9


def test_section_defaults():
    s = vm.Section(10.0, 12.0, 100.0)
    assert s.polar_inertia == 100.0
    assert s.y_top == s.y_bottom == pytest.approx(math.sqrt(3 * 12.0 / 10.0))


BAD_BRIDGES = [
    (dict(element_lengths=[1.0, -2.0]), "element_lengths\\[1\\]"),
    (dict(sections=[SECTION] * 3), "sections has 3 entries"),
    (dict(supports=[0.0, 2.5]), "not on a node"),
    (dict(supports=[0.0, 9.0]), "outside the bridge"),
    (dict(youngs_modulus=-1.0), "youngs_modulus"),
    (dict(poisson_ratio=0.7), "poisson_ratio"),
    (dict(damping_ratio=1.5), "damping_ratio"),
    (dict(points={"P": 7.0}), "outside the bridge"),
]


@pytest.mark.parametrize(("change", "message"), BAD_BRIDGES)
def test_bad_bridge_input_names_the_field(change, message):
    kwargs = dict(element_lengths=[2.0, 2.0], sections=[SECTION] * 2, supports=[0.0, 4.0],
                  youngs_modulus=E, poisson_ratio=NU, density=RHO)
    kwargs.update(change)
    with pytest.raises(ValueError, match=message):
        vm.Bridge(**kwargs)


def test_bad_section_and_queries():
    with pytest.raises(ValueError, match="Section.area"):
        vm.Section(-1.0, 1.0, 1.0)
    bridge = vm.bridges.song_choi_3span()
    with pytest.raises(ValueError, match="outside the bridge"):
        bridge.output_row(80.0, "deflection")
    with pytest.raises(ValueError, match="track = 5"):
        bridge.output_row("A", "deflection", track=5)
    with pytest.raises(ValueError, match="point 'Z'"):
        bridge.output_row("Z", "deflection")
    with pytest.raises(ValueError, match="quantity"):
        bridge.output_row("A", "shear")
