"""The shipped per-algorithm followers: pretrained-ALGO specs."""

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from agents.policies import make_policy, shipped  # noqa: E402
from vfl_env import FollowTheLeaderVectorEnv  # noqa: E402


@pytest.mark.parametrize("name", shipped.SHIPPED_NAMES)
def test_every_shipped_follower_is_its_folder_as_an_sb3_spec(name):
    assert shipped.shipped_dir(f"pretrained-{name}") == shipped.PRETRAINED_DIR / name
    assert (shipped.PRETRAINED_DIR / name / "model.zip").is_file()
    env = FollowTheLeaderVectorEnv(num_envs=3)
    obs, _ = env.reset(seed=2)
    a, _ = make_policy(f"pretrained-{name}", env).predict(obs, deterministic=True)
    b, _ = make_policy(f"sb3:{shipped.PRETRAINED_DIR / name}", env).predict(obs, deterministic=True)
    np.testing.assert_array_equal(a, b)


def test_an_algorithm_not_shipped_is_refused_by_name(tmp_path, monkeypatch):
    import agents.common.shipped

    monkeypatch.setattr(agents.common.shipped, "PRETRAINED_DIR", tmp_path)
    env = FollowTheLeaderVectorEnv(num_envs=1)
    with pytest.raises(ValueError, match=r"policy 'pretrained-td3' is not shipped with this install"):
        make_policy("pretrained-td3", env)
    assert shipped.shipped_dir("pretrained-a2c") is None and shipped.shipped_dir("pretrained") == tmp_path
