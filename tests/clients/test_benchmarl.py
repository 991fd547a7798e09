"""BenchMARL: a MAPPO experiment on the formation task, a few hundred frames."""

from __future__ import annotations

import pytest

pytest.importorskip("benchmarl", reason="BenchMARL is not installed (make test-clients)")


def test_mappo_runs_on_the_formation_task(tmp_path):
    from benchmarl.algorithms import MappoConfig
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models.mlp import MlpConfig

    from agents.training.benchmarl_task import VflTask

    config = ExperimentConfig.get_from_yaml()
    config.sampling_device = config.train_device = config.buffer_device = "cpu"
    config.max_n_frames = 400
    config.on_policy_collected_frames_per_batch = 200
    config.on_policy_n_envs_per_worker = 2
    config.on_policy_n_minibatch_iters = 1
    config.on_policy_minibatch_size = 100
    config.evaluation = False
    config.loggers = []
    config.create_json = False
    config.save_folder = str(tmp_path)
    config.checkpoint_at_end = False
    task = VflTask.FORMATION.get_task(config={"n_followers": 2, "max_cycles": 50})
    experiment = Experiment(task=task, algorithm_config=MappoConfig.get_from_yaml(),
                            model_config=MlpConfig.get_from_yaml(), seed=0, config=config)
    experiment.run()
    assert experiment.total_frames >= 400
    agents = sorted(a for group in experiment.group_map.values() for a in group)
    assert agents == ["follower_0", "follower_1"]
