import pytest

from agents.training.train import TrainArgs, main

#: a leader of the user's own, written into the user's folder by the ``user_folder`` fixture
ZIGZAG = '''
def zigzag(t):
    """A leader of the user's own: 0.8 m/s, turning left then right every 2 s."""
    return 0.8, 0.4 if int(t) % 4 < 2 else -0.4
'''


@pytest.fixture(name="user_folder")
def user_folder_fixture(tmp_path):
    """A user's folder holding ``usermaneuvers.py`` and ``my_maneuver.py``, each defining ``zigzag``
    (not on sys.path, not the current folder: the test decides)."""
    folder = tmp_path / "user"
    folder.mkdir()
    for name in ("usermaneuvers.py", "my_maneuver.py"):
        (folder / name).write_text(ZIGZAG)
    return folder


#: a PPO run small enough for a test: two rollouts of 2 envs x 64 steps
TINY = {"n_steps": 64, "batch_size": 64, "n_epochs": 2}


def tiny_args(save_dir, **changes) -> TrainArgs:
    values = {"algo": "ppo", "total_timesteps": 256, "n_envs": 2, "seed": 0, "save_dir": str(save_dir),
              "progress_bar": False, "overrides": dict(TINY), "eval_seeds": 0}
    values.update(changes)
    return TrainArgs(**values)


@pytest.fixture(name="tiny_args", scope="session")
def tiny_args_fixture():
    """``tiny_args(save_dir, **changes)``: TrainArgs of a run small enough for a test."""
    return tiny_args


@pytest.fixture(scope="session")
def tiny_run(tmp_path_factory):
    """One tiny PPO run shared by the tests that only need some trained model."""
    save = tmp_path_factory.mktemp("tiny_ppo")
    summary = main(tiny_args(save))
    return save, summary


def interrupt_training(patch, steps: int, after_step: bool = False) -> None:
    """Make the next ``vfl train`` run raise KeyboardInterrupt (Ctrl-C) in the checkpoint callback at the
    first step past ``steps`` env steps (``after_step``: once that step's callback work, a checkpoint
    included, is done); ``patch`` is a ``monkeypatch`` (or its ``context()``)."""
    import agents.training.build

    original = agents.training.build.checkpoint_callback

    def interrupted(*args):
        callback = original(*args)
        on_step = callback._on_step

        def step():
            result = on_step() if after_step else None
            if callback.num_timesteps > steps:
                raise KeyboardInterrupt
            return result if after_step else on_step()

        callback._on_step = step
        return callback

    patch.setattr(agents.training.build, "checkpoint_callback", interrupted)


@pytest.fixture(name="interrupt_training", scope="session")
def interrupt_training_fixture():
    """:func:`interrupt_training`: Ctrl-C a training run past a number of env steps."""
    return interrupt_training
