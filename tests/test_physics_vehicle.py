"""Vehicle YAML validation, and static equilibrium against the vehicles' own weights and
the axle loads of seed 000 figure 3."""
import pathlib

import numpy as np
import pytest
import yaml

from railvib.config import ConfigError
from railvib.physics import Defect, load_vehicle, simulate_passage
from railvib.physics.vehicle import G_M_S2, eigenfrequencies_on_rigid_track

ROOT = pathlib.Path(__file__).resolve().parents[1]
VEHICLES = ROOT / "config" / "vehicles"


def yaml_mass_kg(name):
    """Total mass summed straight from the YAML file (not through the loader)."""
    data = yaml.safe_load((VEHICLES / f"{name}.yaml").read_text())
    m = sum(b["mass_kg"] for b in data["bodies"]) + sum(w["mass_kg"] for w in data["wheelsets"])
    return m + sum(w["resilient"]["tyre_mass_kg"] for w in data["wheelsets"] if "resilient" in w)


def static_loads(name):
    r = simulate_passage(name, "ballasted", Defect("none"), 10.0, duration_s=0.002)
    return r.static_wheel_load_n


@pytest.mark.parametrize("name", ["t2006", "am96"])
def test_static_wheel_loads_sum_to_vehicle_weight(name):
    loads = static_loads(name)
    # one wheel per rail in the model: both rails carry the vehicle
    assert 2 * loads.sum() == pytest.approx(yaml_mass_kg(name) * G_M_S2, rel=1e-9)
    assert np.all(loads > 0)


def test_t2006_mass_is_the_t2000_data_sheet_mass():
    assert yaml_mass_kg("t2006") == pytest.approx(35_700, rel=1e-3)


def test_am96_bogie_loads_are_the_axle_loads_of_seed_000_fig3():
    # seed 000 figure 3, tonnes per axle, front to rear (re-typed here)
    axle_t = [12.3, 11.5, 11.4, 11.2, 14.4, 14.4, 15.1, 15.1, 12.9, 12.1, 11.7, 12.5]
    loads_t = 2 * static_loads("am96") / G_M_S2 / 1e3
    # the model's bogies pivot at their centres: each bogie carries its two axle loads
    np.testing.assert_allclose(loads_t.reshape(6, 2).sum(axis=1), np.reshape(axle_t, (6, 2)).sum(axis=1),
                               rtol=0.01)


def test_t2006_bogie_bounce_is_near_16_hz_seed_001():
    veh = load_vehicle("t2006")
    f, vec = eigenfrequencies_on_rigid_track(veh, 1.0e8)
    from railvib.physics.vehicle import assemble
    names = assemble(veh).dof_names
    bogie = [i for i, n in enumerate(names) if n.startswith("bogie_") and n.endswith(".z")]
    # the modes dominated by bogie bounce
    share = (vec[bogie] ** 2).sum(axis=0) / (vec**2).sum(axis=0)
    f_bounce = f[share > 0.5]
    assert len(f_bounce) >= 1 and np.all((14 < f_bounce) & (f_bounce < 18))


def _write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return p


def _t2006_text():
    return (VEHICLES / "t2006.yaml").read_text()


def test_missing_mass_names_file_and_field(tmp_path):
    data = yaml.safe_load(_t2006_text())
    del data["bodies"][1]["mass_kg"]
    p = _write(tmp_path, "nomass.yaml", yaml.safe_dump(data))
    with pytest.raises(ConfigError) as exc:
        load_vehicle(p)
    assert str(p) in str(exc.value) and "bodies[1].mass_kg" in str(exc.value)


def test_negative_stiffness_names_file_and_field(tmp_path):
    data = yaml.safe_load(_t2006_text())
    data["suspensions"][2]["stiffness_n_m"] = -8.2e6
    p = _write(tmp_path, "negk.yaml", yaml.safe_dump(data))
    with pytest.raises(ConfigError) as exc:
        load_vehicle(p)
    assert str(p) in str(exc.value) and "suspensions[2].stiffness_n_m" in str(exc.value)


def test_negative_resilient_wheel_stiffness_and_unknown_body(tmp_path):
    data = yaml.safe_load(_t2006_text())
    data["wheelsets"][0]["resilient"]["stiffness_n_m"] = -1.0
    with pytest.raises(ConfigError, match=r"wheelsets\[0\]\.resilient\.stiffness_n_m"):
        load_vehicle(_write(tmp_path, "a.yaml", yaml.safe_dump(data)))
    data = yaml.safe_load(_t2006_text())
    data["suspensions"][0]["between"] = ["bogie_9", "ws1"]
    with pytest.raises(ConfigError, match=r"suspensions\[0\]\.between\[0\]"):
        load_vehicle(_write(tmp_path, "b.yaml", yaml.safe_dump(data)))


def test_floating_body_is_rejected(tmp_path):
    data = yaml.safe_load(_t2006_text())
    data["suspensions"] = [s for s in data["suspensions"] if s["name"] != "secondary_2"]
    data["suspensions"] = [s for s in data["suspensions"] if not s["name"].startswith("articulation")]
    with pytest.raises(ConfigError, match="suspensions"):
        load_vehicle(_write(tmp_path, "c.yaml", yaml.safe_dump(data)))


def test_wheelsets_out_of_order_and_unknown_field(tmp_path):
    data = yaml.safe_load(_t2006_text())
    data["wheelsets"][1]["x_m"] = -1.0
    with pytest.raises(ConfigError, match=r"wheelsets\[1\]\.x_m"):
        load_vehicle(_write(tmp_path, "d.yaml", yaml.safe_dump(data)))
    data = yaml.safe_load(_t2006_text())
    data["bodies"][0]["mas_kg"] = 1.0
    with pytest.raises(ConfigError, match=r"bodies\[0\]\.mas_kg"):
        load_vehicle(_write(tmp_path, "e.yaml", yaml.safe_dump(data)))


def _one_body_vehicle(tmp_path, name, primary_extra="", body_extra=""):
    text = f"""
name: box
wheel_radius_m: 0.34
bodies:
  - {{name: body, mass_kg: 2000.0, x_m: 0.0{body_extra}}}
wheelsets:
  - {{name: ws1, x_m: 0.0, mass_kg: 400.0}}
suspensions:
  - {{name: primary, between: [body, ws1], x_m: 0.0, stiffness_n_m: 1.0e+6, damping_n_s_m: 0.0{primary_extra}}}
"""
    return load_vehicle(_write(tmp_path, name, text))


def _frequencies_with_wheels_fixed(model):
    import scipy.linalg
    free = [i for i in range(len(model.dof_names)) if i not in set(model.contact_dof)]
    w2 = scipy.linalg.eigh(model.K[np.ix_(free, free)], model.M[np.ix_(free, free)], eigvals_only=True)
    return np.sort(np.sqrt(w2)) / (2 * np.pi), [model.dof_names[i] for i in free]


def test_two_rail_vehicle_rolls_at_the_closed_form_frequency(tmp_path):
    """A body on two springs of k/2 at ±b over fixed wheels: bounce sqrt(k/m)/2π, roll
    sqrt(2 (k/2) b² / I)/2π; without the YAML fields, b is the contact half spacing (0.7175 m)
    and I = m (0.8 m)² (the documented defaults)."""
    from railvib.physics.vehicle import assemble_two_rails
    k, m = 1.0e6, 2000.0
    veh = _one_body_vehicle(tmp_path, "a.yaml", ", lateral_half_spacing_m: 0.9", ", roll_inertia_kg_m2: 800.0")
    f, names = _frequencies_with_wheels_fixed(assemble_two_rails(veh))
    assert names == ["body.z", "body.phi"]
    np.testing.assert_allclose(f, np.sort([np.sqrt(k / m), np.sqrt(k * 0.9**2 / 800.0)]) / (2 * np.pi), rtol=1e-10)
    veh = _one_body_vehicle(tmp_path, "b.yaml")
    f, _ = _frequencies_with_wheels_fixed(assemble_two_rails(veh))
    np.testing.assert_allclose(f, np.sort([np.sqrt(k / m), np.sqrt(k * 0.7175**2 / (m * 0.8**2))]) / (2 * np.pi),
                               rtol=1e-10)
    model = assemble_two_rails(veh)
    assert model.contact_rails == ["left", "right"] and list(model.contact_wheelset) == [0, 0]
    assert model.M[model.contact_dof[0], model.contact_dof[0]] == 200.0  # each wheel half the wheelset


def test_two_rail_fields_are_validated(tmp_path):
    with pytest.raises(ConfigError, match=r"bodies\[0\]\.roll_inertia_kg_m2"):
        _one_body_vehicle(tmp_path, "c.yaml", body_extra=", roll_inertia_kg_m2: -1.0")
    with pytest.raises(ConfigError, match=r"suspensions\[0\]\.lateral_half_spacing_m"):
        _one_body_vehicle(tmp_path, "d.yaml", primary_extra=", lateral_half_spacing_m: -0.5")
    # springs on the centre line cannot hold the body in roll: a free rigid-body motion
    with pytest.raises(ConfigError, match=r"field 'suspensions'.*roll"):
        _one_body_vehicle(tmp_path, "e.yaml", primary_extra=", lateral_half_spacing_m: 0.0")
    data = yaml.safe_load(_t2006_text())
    data["contact_half_spacing_m"] = 0.0
    with pytest.raises(ConfigError, match="contact_half_spacing_m"):
        load_vehicle(_write(tmp_path, "f.yaml", yaml.safe_dump(data)))
