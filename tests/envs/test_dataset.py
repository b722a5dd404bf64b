"""Expert episodes as a Minari dataset: loads, recovers the environment, refuses to overwrite."""

from __future__ import annotations

import numpy as np
import pytest

minari = pytest.importorskip("minari")

from forceplan.envs.dataset import write_dataset  # noqa: E402
from forceplan.planner.errors import ForceplanError  # noqa: E402


def test_dataset_loads_and_recovers_the_environment(tmp_path, monkeypatch):
    out = tmp_path / "ds"
    dataset_id = write_dataset("min-regrasp", 3, out, seed=5)
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(out))
    d = minari.load_dataset(dataset_id)
    assert d.total_episodes == 3
    env = d.recover_environment()
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    assert env.unwrapped.n_candidates == 0  # -v0: the expert's pair ids are its actions
    for ep in d.iterate_episodes():
        assert len(ep.actions) == len(ep.rewards) >= 1
        assert ep.terminations[-1]
        assert np.all(ep.rewards <= 0)
    env.close()


def test_a_relative_out_folder_is_written_and_loads(tmp_path, monkeypatch):
    """``--out DS`` from the working folder, as a user types it."""
    monkeypatch.chdir(tmp_path)
    dataset_id = write_dataset("greedy", 2, "DS", seed=1)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["DS"]  # no temporary folder left
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "DS"))
    assert minari.load_dataset(dataset_id).total_episodes == 2


def test_dataset_refuses_a_non_empty_folder(tmp_path):
    out = tmp_path / "ds"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    with pytest.raises(ForceplanError, match="not an empty folder"):
        write_dataset("greedy", 1, out)
    assert (out / "keep.txt").read_text() == "mine"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ds"]  # no partial folder left


@pytest.mark.parametrize("version, columns", [("v2", 9), ("v3", 10)])
def test_ranked_candidate_datasets_record_the_candidate_expert(
    tmp_path, monkeypatch, version, columns
):
    env_id = f"forceplan/BaxterForceSequence-{version}"
    out = tmp_path / "ds2"
    dataset_id = write_dataset("min-regrasp", 2, out, seed=3, env_id=env_id)
    assert dataset_id == f"{env_id}/min-regrasp-v0"
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(out))
    d = minari.load_dataset(dataset_id)
    env = d.recover_environment()
    assert env.unwrapped.n_candidates == 16 and env.unwrapped.lookahead == 8
    for ep in d.iterate_episodes():
        assert ((ep.actions >= 0) & (ep.actions < 16)).all()
        assert ep.observations["candidates"].shape[1:] == (16, columns)
    env.close()


def test_the_candidate_expert_reaches_min_regrasp_when_its_pairs_are_offered():
    import gymnasium as gym

    from forceplan.envs import ENV_ID
    from forceplan.envs.dataset import CandidateExpert

    # with every pair a candidate (K = P), the expert is min-regrasp itself
    env = gym.make(ENV_ID, n_pairs=24, candidates=24).unwrapped
    for k in range(6):
        env.reset(seed=k, options={"split": "test", "task_index": k})
        ce = CandidateExpert(env, "min-regrasp")
        done = False
        while not done:
            _, _, done, _, info = env.step(ce.action())
        assert info["gripper_moves"] == info["baseline"]["min_regrasp"]
        assert info["failed_choices"] == len(env.baselines().infeasible_forces)


def test_the_same_seed_writes_the_same_episodes(tmp_path, monkeypatch):
    ids = [write_dataset("min-regrasp", 3, tmp_path / f"d{k}", seed=4) for k in range(2)]
    eps = []
    for k, dataset_id in enumerate(ids):
        monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / f"d{k}"))
        eps.append(
            [
                (e.actions.tolist(), e.rewards.tolist())
                for e in minari.load_dataset(dataset_id).iterate_episodes()
            ]
        )
    assert eps[0] == eps[1]
