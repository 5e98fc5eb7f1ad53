"""Every configuration file shipped under config/ loads and validates."""
import pathlib

import pytest

from railvib.acquisition.config import load_device_config
from railvib.campaign import load_campaign
from railvib.config import ConfigError
from railvib.physics import load_track, load_vehicle
from railvib.physics.defects import load_defects

CONFIG = pathlib.Path(__file__).resolve().parents[1] / "config"
SHARED = CONFIG.parents[1] / "shared"


@pytest.mark.parametrize("path", sorted((CONFIG / "sensors").glob("*.yaml")), ids=lambda p: p.name)
def test_sensors_files(path):
    if "hsr_station" in path.name and not SHARED.is_dir():
        pytest.skip("shared data not beside the checkout")
    if "serial" in path.name and not pathlib.Path("/dev/ttyACM0").exists():  # its device is checked at load
        with pytest.raises(ConfigError, match=r"field 'backend.port'.*existing serial device.*/dev/ttyACM0"):
            load_device_config(path)
        return
    assert load_device_config(path).sensors


@pytest.mark.parametrize("path", sorted((CONFIG / "campaigns").glob("*.yaml")), ids=lambda p: p.name)
def test_campaign_files(path):
    if "hsr" in path.name and not SHARED.is_dir():
        pytest.skip("shared data not beside the checkout")
    assert load_campaign(path).nodes


def test_vehicles_tracks_defects():
    for p in (CONFIG / "vehicles").glob("*.yaml"):
        assert load_vehicle(p).total_mass_kg > 0
    for p in (CONFIG / "tracks").glob("*.yaml"):
        assert load_track(p)
    for p in (CONFIG / "defects").glob("*.yaml"):
        assert load_defects(p)
