import numpy as np
import pytest

from vfl_env.sim.config import make_config


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"xi": -0.1}, "xi"),
        ({"xi": 1.5}, "xi"),
        ({"zeta": 0.0}, "zeta"),
        ({"zeta": -1.0}, "zeta"),
        ({"dt": 0.0}, "dt"),
        ({"dt": float("nan")}, "dt"),
        ({"r_min": 3.0, "r_max": 2.0}, "r_min"),
        ({"r_min": 2.0, "r_max": 2.0}, "r_min"),
        ({"maneuver": "zigzag"}, "maneuver"),
        ({"sensing": "lidar"}, "sensing"),
        ({"leader_velocity": "maybe"}, "leader_velocity"),
        ({"n_followers": 2, "formation": [1, 0]}, "cycle"),
        ({"n_followers": 0}, "n_followers"),
        ({"noise_std": -1.0}, "noise_std"),
        ({"dropout": 1.0}, "dropout"),
        ({"v_max": 0.0}, "v_max"),
        ({"max_steps": 0}, "max_steps"),
        ({"desired": (0.1, 0.0)}, "desired slot"),
        ({"desired": (1.0, 2.0, 3.0)}, "desired"),
        ({"render_mode": "ascii"}, "render_mode"),
    ],
)
def test_bad_config_names_the_argument(kwargs, name):
    with pytest.raises(ValueError, match=name):
        make_config(**kwargs)


def test_unknown_keyword_lists_the_known_ones():
    with pytest.raises(TypeError, match="known:.*noise_std"):
        make_config(noise=1.0)
    # Python's own wording, which TorchRL's GymEnv matches to retry without its frameskip keyword
    with pytest.raises(TypeError, match=r"got an unexpected keyword argument 'frameskip' \(and 'foo'\)"):
        make_config(frameskip=4, foo=1)


def test_config_is_frozen_and_derives_values():
    c = make_config(dt=0.01)
    assert c.horizon == 3000
    assert c.parents == (-1,)
    assert np.allclose(c.slots, [[1.5, 1.0]])
    with pytest.raises(AttributeError):
        c.dt = 0.1  # type: ignore[misc]
    assert c.replace(dt=0.1).horizon == 300


def test_per_follower_slots():
    c = make_config(n_followers=2, formation="wedge", desired=[[1.5, 1.0], [1.5, -1.0]])
    assert np.allclose(c.slots, [[1.5, 1.0], [1.5, -1.0]])
