"""A saved follower read from its files without SB3's load (agents.policies.saved): the same actions as
SB3's model, bit for bit the same as the actor taken from the loaded model, and SB3's load for
anything the reader does not cover, saying why."""

import logging
import subprocess
import sys
import zipfile
from contextlib import nullcontext

import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3 import PPO

import vfl_env  # noqa: F401
from agents.policies.saved import SavedNormalizer, Unrecognised, read_saved, read_state_dict
from agents.policies.sb3 import PRETRAINED_DIR, NumpyActor, SB3Policy, _load_model, _load_normalizer

ENV_ID = "vfl_env/FollowTheLeader-v1"
OFF_POLICY = {"learning_starts": 64, "batch_size": 32, "buffer_size": 1000}


@pytest.fixture(scope="module", params=["sac", "td3"])
def off_policy_run(request, tmp_path_factory, tiny_args):
    """A tiny trained SAC or TD3 run of ``vfl train`` (history, features, VecNormalize)."""
    from agents.training.train import main

    save = tmp_path_factory.mktemp(request.param)
    main(tiny_args(save, algo=request.param, total_timesteps=160, overrides=dict(OFF_POLICY)))
    return save, request.param


def _through_sb3(path) -> SB3Policy:
    """The same run loaded as before: SB3's load, VecNormalize's pickle, the actor from the model."""
    files = path / "model.zip", path / "vecnormalize.pkl"
    return SB3Policy(_load_model(files[0]), _load_normalizer(files[1]), str(files[0]))


def _same_steps(a: NumpyActor, b: NumpyActor) -> None:
    assert [k for k, _ in a.steps] == [k for k, _ in b.steps] and a.squash == b.squash
    for (_, x), (_, y) in zip(a.steps, b.steps):
        for u, v in zip(x or (), y or ()):
            assert u.dtype == v.dtype == np.float64 and np.array_equal(u, v)
    assert np.array_equal(a.low, b.low) and np.array_equal(a.high, b.high)


def _check_against_sb3(path, rows: int = 256) -> None:
    fast, slow = SB3Policy.load(path), _through_sb3(path)
    assert fast.loaded_by == "files" and fast._model is None and isinstance(fast.normalizer, SavedNormalizer)
    _same_steps(fast.actor, slow.actor)
    rng = np.random.default_rng(0)
    x = (3 * rng.standard_normal((rows, fast.model_shape[0]))).astype(np.float32)
    assert np.array_equal(fast.normalizer.normalize_obs(x), slow.normalizer.normalize_obs(x))
    for name in ("mean", "var"):
        assert np.array_equal(getattr(fast.normalizer.obs_rms, name), getattr(slow.normalizer.obs_rms, name))
    assert fast.normalizer.obs_rms.count == slow.normalizer.obs_rms.count
    z = fast._normalize(x)
    with torch.no_grad():
        expected, _ = slow.model.predict(z, deterministic=True)
    np.testing.assert_allclose(fast.actor(z), expected, rtol=0, atol=1e-6)  # float32 against float64
    obs = rng.uniform(-2, 2, (rows, fast.obs_dim)).astype(np.float32)
    a, sa = fast.predict(obs, None, np.ones(rows, dtype=bool))
    b, sb = slow.predict(obs, None, np.ones(rows, dtype=bool))
    assert np.array_equal(a, b) and np.array_equal(sa, sb)
    a2, _ = fast.predict(obs[::-1], sa, np.zeros(rows, dtype=bool))
    b2, _ = slow.predict(obs[::-1], sb, np.zeros(rows, dtype=bool))
    assert np.array_equal(a2, b2)
    assert fast._model is None  # deterministic actions never needed SB3's model


def test_shipped_follower_read_from_its_files_acts_as_sb3_loads_it():
    _check_against_sb3(PRETRAINED_DIR)
    policy = SB3Policy.load(PRETRAINED_DIR)
    assert type(policy.model).__name__ == "PPO"  # on demand, through SB3
    action, _ = policy.predict(np.zeros(5, dtype=np.float32), deterministic=False)
    assert action.shape == (2,)


def test_trained_sac_and_td3_read_from_their_files_act_as_sb3_loads_them(off_policy_run):
    save, algo = off_policy_run
    _check_against_sb3(save)
    assert read_saved(save / "model.zip").kind == algo


@pytest.mark.parametrize("algo", ["ppo", "a2c", "sac", "td3", "ddpg"])
def test_every_mlp_policy_kind_and_activation(tmp_path, algo):
    from stable_baselines3 import A2C, DDPG, SAC, TD3

    cls = {"ppo": PPO, "a2c": A2C, "sac": SAC, "td3": TD3, "ddpg": DDPG}[algo]
    activation = torch.nn.ReLU if algo in ("ppo", "a2c") else torch.nn.Tanh  # not the default
    env = gym.make(ENV_ID, sensing="position")
    model = cls("MlpPolicy", env, device="cpu", seed=0,
                policy_kwargs={"net_arch": [24, 16], "activation_fn": activation})
    model.save(tmp_path / "m.zip")
    policy = SB3Policy.load(tmp_path / "m.zip")
    assert policy.loaded_by == "files" and policy.normalizer is None
    _same_steps(policy.actor, NumpyActor.of(model))
    x = np.random.default_rng(2).uniform(-3, 3, (64, 4)).astype(np.float32)
    np.testing.assert_allclose(policy.predict(x)[0], model.predict(x, deterministic=True)[0], rtol=0,
                               atol=1e-6)


def _plain_ppo(tmp_path, **kwargs):
    model = PPO("MlpPolicy", gym.make(ENV_ID, sensing="position"), n_steps=16, batch_size=16, seed=0,
                device="cpu", **kwargs)
    model.save(tmp_path / "m.zip")
    return model


@pytest.mark.parametrize(("kwargs", "why"), [
    ({"policy_kwargs": {"activation_fn": torch.nn.LeakyReLU}}, "activation is .*LeakyReLU"),
    ({"policy_kwargs": {"net_arch": [8]}, "use_sde": True}, "gSDE"),
    ({"policy_kwargs": {"features_extractor_kwargs": {}}}, "policy_kwargs has .*features_extractor_kwargs"),
])
def test_what_the_reader_does_not_cover_loads_through_sb3_and_says_why(tmp_path, caplog, kwargs, why):
    model = _plain_ppo(tmp_path, **kwargs)
    with pytest.raises(Unrecognised, match=why):
        read_saved(tmp_path / "m.zip")
    warns = pytest.warns(UserWarning, match="come from torch") if "features" not in why else nullcontext()
    with caplog.at_level(logging.DEBUG, logger="agents.policies.sb3"), warns:
        policy = SB3Policy.load(tmp_path / "m.zip")
    assert policy.loaded_by == "sb3" and policy._model is not None
    assert any("loaded through SB3" in r.getMessage() and r.levelno == logging.DEBUG for r in caplog.records)
    obs = np.random.default_rng(3).uniform(-1, 1, (8, 4)).astype(np.float32)
    expected = model.predict(obs, deterministic=True)[0]
    np.testing.assert_allclose(policy.predict(obs)[0], expected, rtol=0, atol=1e-6)


def test_a_damaged_or_foreign_zip_is_not_read_and_sb3_names_the_problem(tmp_path, caplog):
    _plain_ppo(tmp_path)
    with zipfile.ZipFile(tmp_path / "m.zip") as zf:
        members = {n: zf.read(n) for n in zf.namelist()}
    members["policy.pth"] = b"not a torch file"
    with zipfile.ZipFile(tmp_path / "bad.zip", "w") as zf:
        for name, raw in members.items():
            zf.writestr(name, raw)
    with pytest.raises(Unrecognised, match="torch's zip format"):
        read_saved(tmp_path / "bad.zip")
    with caplog.at_level(logging.DEBUG, logger="agents.policies.sb3"), pytest.raises(ValueError,
                                                                                      match="could not load"):
        SB3Policy.load(tmp_path / "bad.zip")
    assert any("torch's zip format" in r.getMessage() for r in caplog.records)


def test_state_dict_reader_matches_torch_load(tmp_path):
    import io

    base = torch.arange(40, dtype=torch.float32).reshape(5, 8) / 7
    state = {"a": base, "view": base[1:4, 2:7].t(), "scalar": torch.tensor(2.5, dtype=torch.float64),
             "double": torch.randn(3, 2, dtype=torch.float64, generator=torch.Generator().manual_seed(0)),
             "empty": torch.zeros(0, 3)}
    buf = io.BytesIO()
    torch.save(state, buf)
    read = read_state_dict(buf.getvalue())
    assert set(read) == set(state)
    for name, tensor in state.items():
        assert read[name].dtype == tensor.numpy().dtype and np.array_equal(read[name], tensor.numpy()), name
    half = io.BytesIO()
    torch.save({"h": torch.ones(2, dtype=torch.float16)}, half)
    with pytest.raises(Unrecognised, match="HalfStorage"):
        read_state_dict(half.getvalue())


def test_a_foreign_normaliser_pickle_is_left_to_the_old_reader(tmp_path):
    import pickle

    from agents.policies.saved import read_normalizer

    (tmp_path / "n.pkl").write_bytes(pickle.dumps({"obs_rms": None}))
    with pytest.raises(Unrecognised, match="holds a dict"):
        read_normalizer(tmp_path / "n.pkl")
    with pytest.raises(ValueError, match="not a VecNormalize"):
        from agents.policies.sb3 import _read_normalizer

        _read_normalizer(tmp_path / "n.pkl")


def test_the_shipped_follower_runs_without_importing_torch_or_sb3():
    code = ("import sys, numpy as np, gymnasium as gym, vfl_env\n"
            "from agents.policies import make_policy\n"
            "p = make_policy('pretrained', gym.make('vfl_env/FollowTheLeader-v1'))\n"
            "a, s = p.predict(np.zeros((3, 5), dtype=np.float32))\n"
            "print(a.shape, sorted(m for m in ('torch', 'stable_baselines3') if m in sys.modules))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "(3, 2) []"


def test_vfl_debug_says_how_the_follower_was_loaded(capsys, monkeypatch):
    from agents.cli import main as cli

    argv = ["evaluate", "--policies", "pretrained", "--maneuvers", "paper", "--slots", "1.5,1",
            "--seeds", "1", "--noise", "0", "--max-steps", "5", "--no-progress", "--workers", "1"]
    cli(argv)
    assert "read from its files" not in capsys.readouterr().err
    monkeypatch.setenv("VFL_DEBUG", "1")
    cli(argv)
    assert "pretrained/model.zip': the actor-critic actor read from its files (no SB3 load)" in \
        capsys.readouterr().err
    assert not logging.getLogger("agents").handlers  # undone when the command ends
