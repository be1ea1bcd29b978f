"""The thin torch module (extra 'mujoco'): one source of formulas, reward mixing, discriminator, the loop.

Skipped where the extra is not installed (the tabular suite needs none of it); CI installs it.
"""

import csv
import math

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("gymnasium")
pytest.importorskip("stable_baselines3")

from tabular_fdiv import DIVERGENCES, FdivError  # noqa: E402
from tabular_fdiv import deep  # noqa: E402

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


def test_wrapper_reports_the_true_reward():
    import gymnasium as gym
    disc = deep.Discriminator(4, 1)
    env = deep.RewardWrapper(gym.make("InvertedPendulum-v5"), disc, "rkl", 0.2)
    obs, _ = env.reset(seed=0)
    a = np.zeros(1, dtype=np.float32)
    _, mixed, _, _, info = env.step(a)
    with torch.no_grad():
        v = disc(torch.as_tensor(obs, dtype=torch.float32)[None], torch.as_tensor(a)[None])
    assert mixed == pytest.approx(float(deep.mixed_reward("rkl", v, info["true_reward"], 0.2)[0]), rel=1e-6)


def test_bad_input():
    with pytest.raises(FdivError, match="demos: cannot read"):
        deep.train_vim("InvertedPendulum-v5", divergence="rkl", demos="/nonexistent.npz", timesteps=10, out="/tmp/x")
    with pytest.raises(FdivError, match="timesteps: must be an integer >= 1"):
        deep.train_expert("InvertedPendulum-v5", timesteps=0, out="/tmp/x")
