"""The thin torch module (extra 'mujoco'): one source of formulas, reward mixing, discriminator, the loop.

Skipped where the extra is not installed (the tabular suite needs none of it); CI installs it.
"""

import csv
import json
import math

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("gymnasium")
pytest.importorskip("stable_baselines3")

from tabular_fdiv import DIVERGENCES, FdivError  # noqa: E402
from tabular_fdiv.mujoco import rundir, vim  # noqa: E402
from tabular_fdiv.mujoco import training as deep  # noqa: E402

ALL = list(DIVERGENCES.values())


@pytest.mark.parametrize("d", ALL, ids=lambda d: d.key)
def test_registry_formulas_are_the_same_in_numpy_and_torch(d):
    v = np.linspace(-4, 4, 33)
    g_np = d.g_f(v)
    g_t = d.g_f(torch.tensor(v, dtype=torch.float64))
    assert torch.is_tensor(g_t)
    assert np.allclose(g_t.numpy(), g_np, rtol=1e-12, atol=1e-12)
    if d.name == "jeffreys":
        with pytest.raises(FdivError, match="numpy arrays only"):
            d.f_star(torch.tensor(g_np))
        return
    s_t = d.f_star(torch.tensor(g_np, dtype=torch.float64))
    assert np.allclose(s_t.numpy(), d.f_star(g_np), rtol=1e-12, atol=1e-12)


def test_formulas_carry_gradients_in_torch():
    v = torch.zeros(3, requires_grad=True)
    deep.variational_objective("rkl", v, v).backward()
    # d/dv [g(v) - f*(g(v))] at v = 0 for rkl: g = -e^v, f*(t) = -1 - log(-t): -1 - (-1) ... = -1 + 1 = 0 per entry / 3
    assert v.grad is not None and torch.allclose(v.grad, torch.zeros(3), atol=1e-12)


@pytest.mark.parametrize("div", ["rkl", "js", "kl"])
def test_reward_mixing_is_exact(div):
    v = torch.tensor([-1.0, 0.0, 2.0], dtype=torch.float64)
    r = torch.tensor([0.5, -1.0, 3.0], dtype=torch.float64)
    d = DIVERGENCES[div]
    want = 0.8 * d.f_star(d.g_f(v.numpy())) + 0.2 * r.numpy()
    assert np.allclose(deep.mixed_reward(div, v, r, 0.2).numpy(), want, rtol=1e-14)
    assert np.allclose(deep.mixed_reward(div, v, r, 1.0).numpy(), r.numpy())
    with pytest.raises(FdivError, match="alpha: must lie in"):
        deep.mixed_reward(div, v, r, 1.5)


@pytest.mark.parametrize("div", ["rkl", "js"])
def test_shifted_reward_is_nonnegative_and_gail_for_js(div):
    clip = 10.0
    off = deep.reward_offset(div, clip)
    v = torch.linspace(-clip, clip, 41, dtype=torch.float64)
    r = deep.imitation_reward(div, v, offset=off)
    assert float(r.min()) == pytest.approx(0.0, abs=1e-12)
    if div == "js":  # GAIL's -log(1 - D), D = sigmoid(V), minus its value at V = -clip
        gail = -torch.log(1 - torch.sigmoid(v))
        assert torch.allclose(r, gail - gail[0], atol=1e-12)


@pytest.mark.parametrize("div", ["rkl", "js"])
def test_imitation_reward_is_higher_where_the_discriminator_says_expert(div):
    """At the optimal discriminator the reward is increasing in p/q: it pulls the learner to the expert."""
    d = DIVERGENCES[div]
    ratios = np.array([0.25, 1.0, 4.0])  # p/q
    t = d.f_prime(ratios)  # the optimal phi = g_f(V*)
    reward = d.f_star(t)
    assert np.all(np.diff(reward) > 0)


@pytest.mark.parametrize("div", ["rkl", "js"])
def test_discriminator_objective_rises_on_a_separable_toy(div):
    torch.manual_seed(0)
    disc = deep.Discriminator(2, 1)
    opt = torch.optim.Adam(disc.parameters(), lr=1e-2)
    g = torch.Generator().manual_seed(1)
    e_obs, l_obs = torch.randn(256, 2, generator=g) + 1.0, torch.randn(256, 2, generator=g) - 1.0
    e_act, l_act = torch.ones(256, 1), -torch.ones(256, 1)
    with torch.no_grad():
        start = float(deep.variational_objective(div, disc(e_obs, e_act), disc(l_obs, l_act)))
    for _ in range(200):
        obj = deep.variational_objective(div, disc(e_obs, e_act), disc(l_obs, l_act))
        opt.zero_grad()
        (-obj).backward()
        opt.step()
    with torch.no_grad():
        end = float(deep.variational_objective(div, disc(e_obs, e_act), disc(l_obs, l_act)))
    assert end > start + 0.1 and end > 0
    # js is bounded by 2 log 2 (twice the textbook value)
    if div == "js":
        assert end <= 2 * math.log(2) + 1e-6


def test_loop_runs_logs_and_resumes(tmp_path):
    gym = pytest.importorskip("gymnasium")
    try:
        gym.make("InvertedPendulum-v5")
    except Exception as e:  # pragma: no cover
        pytest.fail(f"MuJoCo environment unavailable: {e}")
    ex = deep.train_expert("InvertedPendulum-v5", timesteps=1024, out=tmp_path / "expert", episodes=2, n_steps=512)
    assert ex["demo_pairs"] > 0 and (tmp_path / "expert" / "demos.npz").exists()
    run = tmp_path / "run"
    r1 = deep.train_vim("InvertedPendulum-v5", divergence="rkl", demos=tmp_path / "expert" / "demos.npz",
                        timesteps=512, out=run, n_steps=256, disc_steps=3, batch=64)
    assert r1["steps"] == 512 and r1["resumed_from"] == 0
    r2 = deep.train_vim("InvertedPendulum-v5", divergence="rkl", demos=tmp_path / "expert" / "demos.npz",
                        timesteps=768, out=run, n_steps=256, disc_steps=3, batch=64)
    assert r2["resumed_from"] == 512 and r2["steps"] == 768
    rows = list(csv.DictReader(open(run / "progress.csv")))
    assert [int(r["steps"]) for r in rows] == [256, 512, 768]
    assert all(math.isfinite(float(r["divergence_estimate"])) for r in rows)
    from tabular_fdiv.paper.figures import plot_runs  # reads the CSV logs; no torch needed

    fig = plot_runs([run])
    assert fig.axes and fig.axes[0].get_lines()


def test_snapshot_is_the_network_in_numpy():
    torch.manual_seed(3)
    disc = deep.Discriminator(4, 1, clip=0.5)
    x = torch.randn(50, 5) * 3
    with torch.no_grad():
        want = disc(x[:, :4], x[:, 4:]).numpy()
    got = disc.snapshot()(x.numpy())
    assert np.allclose(got, want, atol=1e-6) and np.abs(got).max() <= 0.5  # the clip too


def _pairs(obs, act):
    return torch.as_tensor(np.concatenate([obs, act], axis=1), dtype=torch.float32)


@pytest.mark.parametrize("div", ["rkl", "js"])
def test_vec_wrapper_scores_every_environment_per_step(div):
    disc = deep.Discriminator(4, 1)
    env = deep.VIMRewardVecEnv(deep.make_vec_env("InvertedPendulum-v5", 3), disc, div, 0.2, timing="step")
    env.seed(0)
    obs = env.reset()
    env.set_scale(2.0)
    a = np.array([[0.5], [-1.0], [0.0]], dtype=np.float32)
    _, mixed, _, infos = env.step(a)
    true = np.array([i["true_reward"] for i in infos])
    with torch.no_grad():
        v = disc(*torch.split(_pairs(obs, a), [4, 1], dim=1))
    want = deep.mixed_reward(div, v.double(), torch.as_tensor(true), 0.2, offset=env.offset, scale=2.0).numpy()
    assert mixed.shape == (3,) and np.allclose(mixed, want, rtol=1e-5)


def test_vec_wrapper_rollout_timing_relabels_a_rollout():
    disc = deep.Discriminator(4, 1)
    env = deep.VIMRewardVecEnv(deep.make_vec_env("InvertedPendulum-v5", 2), disc, "rkl", 0.2)
    assert env.timing == "rollout"
    env.reset()
    _, r, _, infos = env.step(np.zeros((2, 1), np.float32))
    assert np.allclose(r, 0.2 * np.array([i["true_reward"] for i in infos]))  # the true share only, at the step
    rewards = np.ones((3, 2), np.float32)
    imitation = np.arange(6.0)
    env.set_scale(4.0)
    env.relabel(rewards, imitation)
    assert np.allclose(rewards, 1 + 0.8 * imitation.reshape(3, 2) / 4.0)


def test_rollout_rewards_reach_ppo_with_their_advantages(tmp_path):
    """reward_timing='rollout': after the callback the buffer holds alpha r + (1 - alpha) imitation / scale
    (with the updated discriminator) and GAE computed from those rewards."""
    from stable_baselines3 import PPO

    ex = deep.train_expert("InvertedPendulum-v5", timesteps=256, out=tmp_path / "e", episodes=1, n_steps=128)
    assert ex["demo_pairs"] > 0
    demos = rundir.load_demos(tmp_path / "e" / "demos.npz")
    disc = deep.Discriminator(4, 1)
    wrapper = deep.VIMRewardVecEnv(deep.make_vec_env("InvertedPendulum-v5", 2), disc, "js", 0.2,
                                   imitation_scale="running")
    seen = {}

    class Spy(vim.VIMCallback):
        def _on_step(self):
            seen.setdefault("true", []).append([i["true_reward"] for i in self.locals["infos"]])
            return True

        def _on_rollout_end(self):
            super()._on_rollout_end()
            buf = self.model.rollout_buffer
            seen.update(rewards=buf.rewards.copy(), adv=buf.advantages.copy(), values=buf.values.copy(),
                        starts=buf.episode_starts.copy(), obs=buf.observations.copy(), act=buf.actions.copy(),
                        last=self.locals["values"].numpy().ravel(), dones=self.locals["dones"].copy(),
                        gamma=buf.gamma, lam=buf.gae_lambda, scale=self.wrapper.scale,
                        trunc=[[i.get("TimeLimit.truncated", False) for i in self.locals["infos"]]])

    opt = torch.optim.Adam(disc.parameters(), lr=1e-3)
    tmp_path.joinpath("run").mkdir()
    cb = Spy(wrapper, opt, demos, tmp_path / "run", 2, 32, np.random.default_rng(0), 64, 0.0, 1e9, None)
    model = PPO("MlpPolicy", wrapper, n_steps=32, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(64, callback=cb)
    true = np.array(seen["true"])
    with torch.no_grad():
        flat = _pairs(seen["obs"].reshape(-1, 4), np.clip(seen["act"].reshape(-1, 1), -3, 3))
        v = disc(flat[:, :4], flat[:, 4:]).double()
    imitation = deep.imitation_reward("js", v, offset=wrapper.offset).numpy().reshape(32, 2)
    assert seen["scale"] != 1.0
    # no truncation in 32 steps of InvertedPendulum (1,000-step limit): no bootstrapped value was added
    assert np.allclose(seen["rewards"], 0.2 * true + 0.8 * imitation / seen["scale"], rtol=1e-4, atol=1e-5)
    adv, last = np.zeros(2), seen["last"]
    for t in reversed(range(32)):  # GAE from the relabelled rewards
        nonterm = 1.0 - (seen["dones"] if t == 31 else seen["starts"][t + 1])
        nxt = last if t == 31 else seen["values"][t + 1]
        delta = seen["rewards"][t] + seen["gamma"] * nxt * nonterm - seen["values"][t]
        adv = delta + seen["gamma"] * seen["lam"] * nonterm * adv
        assert np.allclose(seen["adv"][t], adv, rtol=1e-4, atol=1e-5)


def test_running_scale_logged_and_resume_refuses_other_settings(tmp_path):
    ex = deep.train_expert("InvertedPendulum-v5", timesteps=256, out=tmp_path / "e", episodes=1, n_steps=128)
    assert ex["demo_pairs"] > 0
    demos = tmp_path / "e" / "demos.npz"
    for scale in ("raw", "running"):
        for timing in ("rollout", "step"):
            run = tmp_path / f"{scale}-{timing}"
            r = deep.train_vim("InvertedPendulum-v5", divergence="js", demos=demos, timesteps=256, out=run,
                               n_steps=64, n_envs=2, disc_steps=2, batch=32, imitation_scale=scale,
                               reward_timing=timing)
            rows = list(csv.DictReader(open(run / "progress.csv")))
            assert [int(x["steps"]) for x in rows] == [128, 256] and r["imitation_scale"] == scale  # 64 x 2 envs
            scales = [float(x["imitation_scale"]) for x in rows]
            assert all(s == 1.0 for s in scales) if scale == "raw" else all(0 < s != 1.0 for s in scales)
            cfg = json.loads((run / "config.json").read_text())
            assert (cfg["imitation_scale"], cfg["reward_timing"], cfg["n_envs"]) == (scale, timing, 2)
    with pytest.raises(FdivError, match="started with alpha=0.2, not 0.0"):
        deep.train_vim("InvertedPendulum-v5", divergence="js", demos=demos, timesteps=512, out=tmp_path / "raw-step",
                       n_steps=64, n_envs=2, alpha=0.0, imitation_scale="raw", reward_timing="step")
    with pytest.raises(FdivError, match="started with imitation_scale='raw', not 'running'"):
        deep.train_vim("InvertedPendulum-v5", divergence="js", demos=demos, timesteps=512, out=tmp_path / "raw-step",
                       n_steps=64, n_envs=2, reward_timing="step")


def test_resume_drops_rows_past_the_checkpoint(tmp_path):
    ex = deep.train_expert("InvertedPendulum-v5", timesteps=256, out=tmp_path / "e", episodes=1, n_steps=128)
    assert ex["demo_pairs"] > 0
    kw = dict(divergence="rkl", demos=tmp_path / "e" / "demos.npz", out=tmp_path / "run", n_steps=128,
              disc_steps=2, batch=32, checkpoint_every_s=1e9)
    deep.train_vim("InvertedPendulum-v5", timesteps=256, **kw)
    with open(tmp_path / "run" / "progress.csv", "a", newline="") as fh:  # logged, then killed before a checkpoint
        csv.writer(fh).writerow([384, -999.0, 0.0, 0.0, 1.0, 99.0])
    r = deep.train_vim("InvertedPendulum-v5", timesteps=384, **kw)
    rows = list(csv.DictReader(open(tmp_path / "run" / "progress.csv")))
    assert r["resumed_from"] == 256 and [int(x["steps"]) for x in rows] == [128, 256, 384]
    assert float(rows[-1]["mean_true_return"]) != -999.0
    elapsed = [float(x["elapsed_s"]) for x in rows]
    assert elapsed == sorted(elapsed) and elapsed[-1] < 99.0  # the wall time goes on from the checkpoint's row


class _Stop(Exception):
    pass


def test_expert_logs_its_curve_and_resumes_from_its_checkpoint(tmp_path):
    out = tmp_path / "expert"
    seen: list[dict] = []

    def stop_after_three(row: dict) -> None:
        seen.append(row)
        if len(seen) == 3:
            raise _Stop  # an interruption inside the third rollout's callback: its row is logged, not trained on

    with pytest.raises(_Stop):
        deep.train_expert("InvertedPendulum-v5", timesteps=768, out=out, episodes=1, n_steps=128,
                          checkpoint_every_s=0, on_chunk=stop_after_three)
    assert [r["steps"] for r in seen] == [128, 256, 384] and all(r["timesteps"] == 768 for r in seen)
    assert (out / "expert-checkpoint.zip").exists() and not (out / "expert.json").exists()
    rows = list(csv.DictReader(open(out / "expert-progress.csv")))
    assert [int(r["steps"]) for r in rows] == [128, 256, 384]
    with pytest.raises(FdivError, match="started with seed=0, not 1"):
        deep.train_expert("InvertedPendulum-v5", timesteps=768, out=out, episodes=1, n_steps=128, seed=1)
    again: list[dict] = []
    ex = deep.train_expert("InvertedPendulum-v5", timesteps=768, out=out, episodes=1, on_chunk=again.append)
    # (n_steps left at its default: the checkpoint's 128 are kept)
    assert ex["resumed_from"] == 256  # the last checkpoint: PPO had trained on two rollouts
    assert ex["timesteps"] == 768 and [r["steps"] for r in again] == [384, 512, 640, 768]
    rows = list(csv.DictReader(open(out / "expert-progress.csv")))
    assert [int(r["steps"]) for r in rows] == [128, 256, 384, 512, 640, 768]  # the third row dropped, redone
    elapsed = [float(r["elapsed_s"]) for r in rows]
    assert elapsed == sorted(elapsed) and ex["elapsed_s"] >= elapsed[-1] > ex["learn_s"] > 0
    assert not (out / "expert-checkpoint.zip").exists()  # expert.zip is the finished model
    assert json.loads((out / "expert.json").read_text())["resumed_from"] == 256
    import zipfile

    with zipfile.ZipFile(out / "demos.npz") as z:
        assert {i.compress_type for i in z.infolist()} == {zipfile.ZIP_DEFLATED}
    from tabular_fdiv.mujoco.runlogs import find_runs

    assert find_runs(tmp_path) == []  # the expert's files are not taken for a VIM run


def test_bad_input():
    with pytest.raises(FdivError, match="demos: cannot read"):
        deep.train_vim("InvertedPendulum-v5", divergence="rkl", demos="/nonexistent.npz", timesteps=10, out="/tmp/x")
    with pytest.raises(FdivError, match="timesteps: must be an integer >= 1"):
        deep.train_expert("InvertedPendulum-v5", timesteps=0, out="/tmp/x")
    with pytest.raises(FdivError, match="imitation_scale: must be one of raw, running"):
        deep.train_vim("InvertedPendulum-v5", divergence="rkl", demos="/nonexistent.npz", timesteps=10, out="/tmp/x",
                       imitation_scale="std")
    with pytest.raises(FdivError, match="reward_timing"):
        deep.train_vim("InvertedPendulum-v5", divergence="rkl", demos="/nonexistent.npz", timesteps=10, out="/tmp/x",
                       reward_timing="later")
    with pytest.raises(FdivError, match="n_envs"):
        deep.make_vec_env("InvertedPendulum-v5", 0)


def test_probe_splits_a_checkpoint_return_into_the_reward_terms(tmp_path):
    """examples/mujoco_probe.py: Hopper's info terms sum to each step's reward, so to the episode's return."""
    import importlib.util
    from pathlib import Path

    spec = importlib.util.spec_from_file_location(
        "mujoco_probe", Path(__file__).resolve().parent.parent / "examples" / "mujoco_probe.py")
    probe = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(probe)
    ex = deep.train_expert("Hopper-v5", timesteps=256, out=tmp_path / "e", episodes=1, n_steps=128)
    assert ex["demo_pairs"] > 0
    run = tmp_path / "run"
    deep.train_vim("Hopper-v5", divergence="rkl", demos=tmp_path / "e" / "demos.npz", timesteps=256, out=run,
                   n_steps=128, disc_steps=1, batch=16)
    row = probe.probe(run, episodes=2, seed=5, deterministic=False)
    assert row["env"] == "Hopper-v5" and len(row["lengths"]) == 2 and min(row["lengths"]) >= 1
    assert {"reward_forward", "reward_ctrl", "reward_survive"} <= set(row["terms"])
    assert math.isclose(sum(row["terms"].values()), row["return"], rel_tol=1e-9, abs_tol=1e-9)


def test_probe_bad_input_is_one_line_and_exit_2(tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parent.parent / "examples" / "mujoco_probe.py"
    (tmp_path / "r").mkdir()
    (tmp_path / "r" / "checkpoint.zip").write_bytes(b"not a zip")
    (tmp_path / "r" / "config.json").write_text(json.dumps({"env": "Hopper-v5", "divergence": "rkl"}))
    for args, match in (([str(tmp_path / "none")], "no checkpoint.zip"),
                        ([str(tmp_path / "r"), "--episodes", "0"], "episodes: must be >= 1"),
                        ([str(tmp_path / "r")], "cannot load")):
        out = subprocess.run([sys.executable, str(script), *args], capture_output=True, text=True)
        assert out.returncode == 2 and out.stderr.startswith("error: ") and match in out.stderr, (args, out.stderr)
        assert len(out.stderr.strip().splitlines()) == 1 and not out.stdout


def test_weights_log_every_discriminator_batch_and_resume(tmp_path):
    from tabular_fdiv.mujoco.runlogs import WEIGHT_COLUMNS, load_weights, weighting_ratio

    demos = tmp_path / "demos.npz"
    np.savez(demos, observations=np.random.default_rng(0).normal(size=(64, 4)).astype(np.float32),
             actions=np.random.default_rng(1).normal(size=(64, 1)).astype(np.float32))
    out = tmp_path / "run"
    deep.train_vim("InvertedPendulum-v5", divergence="rkl", demos=demos, timesteps=256, out=out, n_steps=64,
                   disc_steps=3, batch=17, checkpoint_every_s=0)  # odd: the median is one sample's
    w = load_weights(out)
    assert list(w) == list(WEIGHT_COLUMNS) and len(w["steps"]) == 4 * 3  # 4 rollouts x 3 batches
    assert list(w["update"]) == [0, 0, 0, 1, 1, 1, 2, 2, 2, 3, 3, 3] and list(w["batch"][:3]) == [0, 1, 2]
    assert (w["offset"] == -11.0).all()  # rkl's least reward on [-10, 10]: -1 - 10
    assert (w["expert_g_q10"] <= w["expert_g_q50"]).all() and (w["learner_reward_q50"] <= w["learner_reward_q90"]).all()
    # rkl: g_f(V) = -exp(V), f*(g_f(V)) = -1 - V, both monotone: the medians are the same sample's
    assert np.allclose(w["expert_reward_q50"], -1.0 - np.log(-w["expert_g_q50"]), atol=1e-9)
    steps, ratio = weighting_ratio(out)
    assert len(ratio) == 12 and np.isfinite(ratio).all() and (ratio > 0).all()
    deep.train_vim("InvertedPendulum-v5", divergence="rkl", demos=demos, timesteps=384, out=out, n_steps=64,
                   disc_steps=3, batch=17, checkpoint_every_s=0)
    w = load_weights(out)
    assert len(w["steps"]) == 6 * 3 and list(w["update"][-3:]) == [5, 5, 5] and (np.diff(w["steps"]) >= 0).all()


def test_demos_checkpoints_and_devices_are_validated(tmp_path):
    bad = tmp_path / "nan.npz"
    obs = np.zeros((8, 4), np.float32)
    obs[3, 2] = np.nan
    np.savez(bad, observations=obs, actions=np.zeros((8, 1), np.float32))
    with pytest.raises(FdivError, match=r"demos: observations in .* must be finite \(got nan in row 3\)"):
        deep.train_vim("InvertedPendulum-v5", divergence="rkl", demos=bad, timesteps=64, out=tmp_path / "r")
    assert not (tmp_path / "r").exists()
    good = tmp_path / "demos.npz"
    np.savez(good, observations=np.zeros((8, 4), np.float32), actions=np.zeros((8, 1), np.float32))
    out = tmp_path / "run"
    deep.train_vim("InvertedPendulum-v5", divergence="rkl", demos=good, timesteps=128, out=out, n_steps=64)
    (out / "checkpoint.zip").write_bytes(b"not a zip")
    with pytest.raises(FdivError, match="checkpoint: cannot load .*checkpoint.zip"):
        deep.train_vim("InvertedPendulum-v5", divergence="rkl", demos=good, timesteps=256, out=out, n_steps=64)
    import torch
    from typer.testing import CliRunner

    from tabular_fdiv_cli.app import app

    if not torch.cuda.is_available():
        with pytest.raises(FdivError, match="device: cuda is not available"):
            deep.check_device("cuda")
        res = CliRunner().invoke(app, ["mujoco", "train", "--env", "InvertedPendulum-v5", "--divergence", "rkl",
                                       "--demos", str(good), "--timesteps", "64", "--out", str(tmp_path / "c"),
                                       "--device", "cuda"])
        assert res.exit_code == 2 and res.stderr.startswith("error: device: cuda is not available")
        assert not (tmp_path / "c").exists()
    with pytest.raises(FdivError, match="env: not a supported MuJoCo task"):
        deep.train_vim("FrozenLake-v1", divergence="rkl", demos=good, timesteps=64, out=tmp_path / "f")


def test_expert_stopping_rule_and_sac(tmp_path):
    from tabular_fdiv.mujoco.runlogs import EXPERT_REFERENCES, expert_stop

    assert expert_stop([], 0.0, 100.0) is None
    assert expert_stop([10.0, 81.0], 1.0, 100.0) == "reference"  # (81 - 1) / 99 >= 0.8
    assert expert_stop([10.0, 50.0, 51, 51, 51, 51, 51], 0.0, 1000.0) == "plateau"  # +1 < 2% of 1000 over 5
    assert expert_stop([10.0, 50.0, 51, 51, 51, 51, 90], 0.0, 1000.0) is None
    assert EXPERT_REFERENCES["Hopper"] == 3542.2 and "Pusher" not in EXPERT_REFERENCES
    out = tmp_path / "sac"
    ex = deep.train_expert("InvertedPendulum-v5", timesteps=300, out=out, episodes=1, algo="sac", eval_every=150,
                           eval_episodes=1)
    assert ex["algo"] == "sac" and ex["evaluations"] == 2 and ex["stopped"] in ("budget", "reference")
    assert ex["reference_return"] == 1000.0 and "tianshou" in ex["reference_source"]
    rows = list(csv.DictReader(open(out / "expert-eval.csv")))
    assert [int(r["steps"]) for r in rows] == [150, 300]
    assert deep.train_expert("InvertedPendulum-v5", timesteps=300, out=out, algo="sac") == ex  # finished: reported
    with pytest.raises(FdivError, match="started with algo='sac', not 'ppo'"):
        deep.train_expert("InvertedPendulum-v5", timesteps=300, out=out)


def test_a_config_that_is_json_null_is_refused_in_one_line(tmp_path):
    """A run folder whose config.json holds ``null`` is not a run's config: refused, never a traceback."""
    from tabular_fdiv.errors import FdivError
    from tabular_fdiv.mujoco.runlogs import run_dir_state

    (tmp_path / "config.json").write_text("null")
    with pytest.raises(FdivError, match="is not a run's config"):
        run_dir_state(tmp_path, {"env": "Hopper-v5"}, timesteps=10)
    assert run_dir_state(tmp_path, {"env": "Hopper-v5"}, timesteps=10, force=True) == ("new", 0)
