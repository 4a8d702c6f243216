"""Ensemble layers and normalizers of ai_agent.models."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ai_agent.models import EnsembleLinear, EnsembleMLP, RunningNormalizer


def test_ensemble_linear_equals_a_loop_over_members() -> None:
    torch.manual_seed(0)
    layer = EnsembleLinear(members=5, in_features=10, out_features=7)
    x = torch.randn(5, 33, 10)
    out = layer(x)
    assert out.shape == (5, 33, 7)
    for e in range(5):
        ref = x[e] @ layer.weight[e] + layer.bias[e]
        torch.testing.assert_close(out[e], ref)


def test_ensemble_linear_broadcasts_a_shared_input_to_every_member() -> None:
    torch.manual_seed(0)
    layer = EnsembleLinear(4, 3, 2)
    x = torch.randn(1, 8, 3)
    torch.testing.assert_close(layer(x), layer(x.expand(4, -1, -1)))


def test_members_are_initialized_independently_like_nn_linear() -> None:
    torch.manual_seed(0)
    layer = EnsembleLinear(5, 64, 64)
    bound = 1 / 64**0.5
    assert layer.weight.abs().max() <= bound and layer.bias.abs().max() <= bound
    assert not torch.allclose(layer.weight[0], layer.weight[1])
    # Uniform on +-bound has variance bound^2 / 3.
    assert layer.weight.var().item() == pytest.approx(bound**2 / 3, rel=0.05)


def test_ensemble_linear_rejects_bad_shapes() -> None:
    layer = EnsembleLinear(5, 10, 8)
    with pytest.raises(ValueError, match=r"expects \[E=5 or 1, batch, 10\]"):
        layer(torch.zeros(3, 2, 10))
    with pytest.raises(ValueError, match="members must be a positive int"):
        EnsembleLinear(0, 1, 1)


def test_mlp_fixed_and_learned_std() -> None:
    torch.manual_seed(0)
    fixed = EnsembleMLP(5, 10, 8, hidden=(64, 64), fixed_std=1e-3)
    mean, std = fixed(torch.randn(1, 16, 10))
    assert mean.shape == std.shape == (5, 16, 8) and torch.all(std == 1e-3)
    learned = EnsembleMLP(5, 10, 8, fixed_std=None, min_std=0.01, max_std=0.5)
    _, std = learned(100 * torch.randn(5, 16, 10))
    assert torch.all(std >= 0.01) and torch.all(std <= 0.5)
    with pytest.raises(ValueError, match="activation 'nope'"):
        EnsembleMLP(5, 10, 8, activation="nope")


def test_normalizer_matches_numpy_over_many_batches() -> None:
    rng = np.random.default_rng(0)
    data = rng.normal(3.0, [0.5, 2.0, 1e-4], size=(1000, 3))
    norm = RunningNormalizer(3, min_std=0.01)
    for chunk in np.array_split(data, 7):
        norm.update(chunk)
    np.testing.assert_allclose(norm.mean, data.mean(axis=0))
    np.testing.assert_allclose(norm.std, np.maximum(data.std(axis=0), 0.01))
    np.testing.assert_allclose(norm.low, data.min(axis=0))
    np.testing.assert_allclose(norm.high, data.max(axis=0))


def test_normalizer_is_the_identity_before_data_and_round_trips_its_state() -> None:
    norm = RunningNormalizer(2)
    # Before any data: mean 0 and std 1 (the identity), and no bounds seen.
    np.testing.assert_array_equal(norm.mean, [0.0, 0.0])
    np.testing.assert_array_equal(norm.std, [1.0, 1.0])
    assert np.all(np.isposinf(norm.low)) and np.all(np.isneginf(norm.high))
    norm.update([[1.0, 2.0], [3.0, 5.0]])
    clone = RunningNormalizer(2)
    clone.load_state_dict(norm.state_dict())
    for name in ("count", "mean", "std", "low", "high"):
        np.testing.assert_array_equal(getattr(clone, name), getattr(norm, name))
    with pytest.raises(ValueError, match="non-finite"):
        norm.update([[np.nan, 0.0]])


def test_input_differences_append_the_raw_difference_of_two_columns() -> None:
    from ai_agent.config import ModelConfig
    from ai_agent.models import EnsembleDynamics

    config = ModelConfig(input_differences=((0, 2, 0.5), (1, 2)))
    dynamics = EnsembleDynamics(3, 1, config)
    rng = np.random.default_rng(0)
    obs = rng.normal([1.0, -2.0, 3.0], [0.5, 2.0, 4.0], size=(200, 3))
    dynamics.update_normalizers(obs, rng.normal(size=(199, 1)), np.zeros(199))
    raw = torch.as_tensor(obs[:7], dtype=torch.float32)
    features = dynamics.features(dynamics.normalize_obs(raw))
    assert features.shape == (7, 5)
    std = dynamics.obs_std
    torch.testing.assert_close(features[:, 3], (raw[:, 0] - 0.5 * raw[:, 2]) / std[0], atol=1e-4, rtol=1e-4)
    torch.testing.assert_close(features[:, 4], (raw[:, 1] - raw[:, 2]) / std[1], atol=1e-4, rtol=1e-4)
    mean, _ = dynamics.predict(dynamics.normalize_obs(raw).unsqueeze(0), torch.zeros(1, 7, 1))
    assert mean.shape == (config.members, 7, 3)
    # Without differences the state input is the state itself.
    assert EnsembleDynamics(3, 1, ModelConfig()).features(raw) is raw


@pytest.mark.parametrize(
    ("value", "names"),
    [("[[0, 9]]", "outside the 3-D"), ("[[0]]", r"entry \[0\]"), ("[0, 1]", "entry 0"), ('"a"', "list of")],
)
def test_input_differences_reject_bad_entries_by_name(value: str, names: str) -> None:
    from ai_agent.config import ModelConfig, apply_overrides
    from ai_agent.models import EnsembleDynamics

    with pytest.raises(ValueError, match=names):
        config = apply_overrides(ModelConfig(), [f"input_differences={value}"])
        EnsembleDynamics(3, 1, config)


def _zero_output(dynamics: object) -> None:
    """Set every member's last layer to output zero (a network that predicts no change)."""
    last = dynamics.transition.mean_head  # type: ignore[attr-defined]
    with torch.no_grad():
        last.weight.zero_()
        last.bias.zero_()


def test_relative_outputs_keep_a_follower_at_its_offset_while_its_leader_moves() -> None:
    from ai_agent.config import ModelConfig
    from ai_agent.models import EnsembleDynamics

    # Column 0 follows column 1 at raw scale k = 0.5: a zero output for column 0 keeps raw_0 - 0.5 raw_1 fixed.
    dynamics = EnsembleDynamics(3, 1, ModelConfig(relative_outputs=((0, 1, 0.5),)))
    rng = np.random.default_rng(0)
    obs = rng.normal([1.0, -2.0, 3.0], [0.5, 2.0, 4.0], size=(200, 3))
    dynamics.update_normalizers(obs, rng.normal(size=(199, 1)), np.zeros(199))
    _zero_output(dynamics)
    with torch.no_grad():
        dynamics.transition.mean_head.bias[..., 1] = 0.3  # column 1 moves by 0.3 normalized units
    raw = torch.as_tensor(obs[:5], dtype=torch.float32)
    mean, _ = dynamics.predict(dynamics.normalize_obs(raw).unsqueeze(0), torch.zeros(1, 5, 1))
    nxt = mean * dynamics.obs_std + dynamics.obs_mean  # [E, 5, 3] raw
    std = dynamics.obs_std
    torch.testing.assert_close(nxt[..., 1] - raw[:, 1], (0.3 * std[1]).expand(nxt.shape[:2]), atol=1e-4, rtol=1e-4)
    torch.testing.assert_close(nxt[..., 0] - 0.5 * nxt[..., 1], (raw[:, 0] - 0.5 * raw[:, 1]).expand(nxt.shape[:2]))
    torch.testing.assert_close(nxt[..., 2], raw[:, 2].expand(nxt.shape[:2]))
    # Without the option the same zero output keeps column 0 itself fixed instead.
    plain = EnsembleDynamics(3, 1, ModelConfig())
    plain.update_normalizers(obs, rng.normal(size=(199, 1)), np.zeros(199))
    _zero_output(plain)
    with torch.no_grad():
        plain.transition.mean_head.bias[..., 1] = 0.3
    mean, _ = plain.predict(plain.normalize_obs(raw).unsqueeze(0), torch.zeros(1, 5, 1))
    torch.testing.assert_close(mean[..., 0], plain.normalize_obs(raw)[:, 0].expand(mean.shape[:2]))


@pytest.mark.parametrize(
    ("value", "names"),
    [("[[0, 9]]", "outside the 3-D"), ("[[0, 1], [1, 2]]", "never as another"), ("[[0, 1], [0, 2]]", "appear once")],
)
def test_relative_outputs_reject_bad_entries_by_name(value: str, names: str) -> None:
    from ai_agent.config import ModelConfig, apply_overrides
    from ai_agent.models import EnsembleDynamics

    with pytest.raises(ValueError, match=names):
        EnsembleDynamics(3, 1, apply_overrides(ModelConfig(), [f"relative_outputs={value}"]))


def test_standardized_deltas_scale_outputs_and_std_by_each_columns_step_std() -> None:
    from ai_agent.config import ModelConfig
    from ai_agent.models import EnsembleDynamics

    dynamics = EnsembleDynamics(2, 1, ModelConfig(standardize_deltas=True, fixed_std=0.1))
    rng = np.random.default_rng(1)
    # Column 0 is a slow random walk, column 1 a fast one.
    obs = np.cumsum(rng.normal(0.0, [0.01, 1.0], size=(500, 2)), axis=0)
    dynamics.update_normalizers(obs, rng.normal(size=(499, 1)), np.zeros(499))
    expected = np.diff(obs, axis=0).std(axis=0) / obs.std(axis=0)
    np.testing.assert_allclose(dynamics.delta_scale.numpy(), expected, rtol=1e-4)
    _zero_output(dynamics)
    with torch.no_grad():
        dynamics.transition.mean_head.bias[:] = 1.0
    state = dynamics.normalize_obs(torch.as_tensor(obs[:3], dtype=torch.float32)).unsqueeze(0)
    mean, std = dynamics.predict(state, torch.zeros(1, 3, 1))
    torch.testing.assert_close(mean - state, dynamics.delta_scale.expand_as(mean))
    torch.testing.assert_close(std, 0.1 * dynamics.delta_scale.expand_as(std))
    assert "delta_norm" in dynamics.normalizer_names
