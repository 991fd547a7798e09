"""vfl info: versions, the shipped files, the JIT cache state, threads."""

import json
from pathlib import Path

import vfl_env
from agents.cli import info as info_cli
from agents.cli import main


def test_info_prints_versions_paths_jit_and_threads(capsys, monkeypatch):
    monkeypatch.setenv("VFL_ENV_THREADS", "1")
    assert main(["info"]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"vfl-env {vfl_env.__version__}")
    for name in ("numpy", "gymnasium", "pettingzoo", "numba"):
        assert f"  {name} " in out
    shipped = Path(info_cli.__file__).parents[1]
    assert str(shipped / "pretrained") in out and "model.zip" in out and "observer-tuned.json" in out
    assert str(shipped / "hyperparams") in out and "ppo.yml" in out and "my_follower.py" in out
    assert "JIT " in out and "VFL_ENV_THREADS=1" in out


def test_info_json_and_a_missing_package_names_its_extra(capsys, monkeypatch):
    from importlib import metadata

    real = metadata.version

    def version(name):
        if name == "rliable":
            raise metadata.PackageNotFoundError(name)
        return real(name)

    monkeypatch.setattr(metadata, "version", version)
    assert main(["info", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["vfl_env"] == vfl_env.__version__ and data["packages"]["rliable"] is None
    assert data["packages"]["numpy"] == real("numpy")
    assert set(data["shipped"]) == {"pretrained", "hyperparams", "examples"}
    assert all(Path(p).is_dir() for p in data["shipped"].values())
    assert data["jit"]["enabled"] in (True, False) and data["threads"]["kernel_threads"] >= 1
    assert 'rliable            not installed: pip install "vfl-env[stats]"' in info_cli.text(data)


def test_info_jit_state_off_and_cold(tmp_path):
    data = info_cli.collect()
    off = {**data, "jit": {**data["jit"], "enabled": False, "VFL_ENV_JIT": "0"}}
    assert "JIT      off (VFL_ENV_JIT=0)" in info_cli.text(off)
    cold = {**data, "jit": {**data["jit"], "enabled": True, "cached": 0, "step_cached": False,
                            "cache_dir": str(tmp_path), "kernels": 5}}
    assert "cold: the first env step compiles the kernel" in info_cli.text(cold)
