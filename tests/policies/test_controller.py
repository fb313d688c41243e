"""The FFNN controller: flat weights, acting in the env, safe files, the evaluator's batched forward."""

from __future__ import annotations

import json
import os
import pickle
from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch
from safetensors.torch import save_file

from assistive_arm_gym import FFNN, ArmSpec, DHJoint, FFNNArch, load_controller, save_controller
from assistive_arm_gym.evaluation.evaluator import _lane_forward
from assistive_arm_gym.policies.network import ControllerFileError, write_controller

pytestmark = pytest.mark.filterwarnings(r"ignore:.*reward returned by .step\(\). must be a float")

ARCHES = [FFNNArch("paper", 8), FFNNArch("joints", 5), FFNNArch("paper", 1)]
ARCH_IDS = ["paper8", "joints5", "paper1"]


def _net(arch, seed=0):
    flat = np.random.default_rng(seed).normal(size=arch.n_params)
    return FFNN.from_flat(flat, arch), flat


# --- flat weights <-> module -------------------------------------------------------------------------


@pytest.mark.parametrize("arch", ARCHES, ids=ARCH_IDS)
def test_n_params(arch):
    net = FFNN(arch)
    assert arch.n_params == sum(p.numel() for p in net.parameters())
    assert arch.n_params == (arch.n_inputs + 1) * arch.hidden + (arch.hidden + 1) * 3


@pytest.mark.parametrize("arch", ARCHES, ids=ARCH_IDS)
def test_flat_vector_to_module_and_back(arch):
    torch.manual_seed(0)
    net = FFNN(arch)
    # module -> flat is torch's own parameters_to_vector
    expected = torch.nn.utils.parameters_to_vector(net.parameters()).detach().numpy()
    np.testing.assert_array_equal(net.get_flat(), expected)
    # flat -> module: the same vector comes back, and the pieces land in the right tensors
    flat = np.random.default_rng(1).normal(size=arch.n_params)
    net.set_flat(flat)
    np.testing.assert_array_equal(torch.nn.utils.parameters_to_vector(net.parameters()).detach().numpy(), flat)
    w1, b1, w2, b2 = arch.unflatten(flat)
    np.testing.assert_array_equal(net.hidden.weight.detach().numpy(), w1)
    np.testing.assert_array_equal(net.hidden.bias.detach().numpy(), b1)
    np.testing.assert_array_equal(net.out.weight.detach().numpy(), w2)
    np.testing.assert_array_equal(net.out.bias.detach().numpy(), b2)
    # and torch's vector_to_parameters agrees with set_flat
    other = FFNN(arch)
    torch.nn.utils.vector_to_parameters(torch.as_tensor(flat), other.parameters())
    np.testing.assert_array_equal(other.get_flat(), FFNN.from_flat(flat, arch).get_flat())


def test_unflatten_is_batched_and_checks_length():
    arch = FFNNArch("joints", 4)
    flats = np.random.default_rng(2).normal(size=(2, 5, arch.n_params))
    w1, b1, w2, b2 = arch.unflatten(flats)
    assert w1.shape == (2, 5, 4, 12) and b1.shape == (2, 5, 4) and w2.shape == (2, 5, 3, 4) and b2.shape == (2, 5, 3)
    np.testing.assert_array_equal(arch.unflatten(flats[1, 3])[2], w2[1, 3])
    with pytest.raises(ValueError, match="weights"):
        arch.unflatten(np.zeros(arch.n_params + 1))
    with pytest.raises(ValueError, match="weights"):
        FFNN(arch).set_flat(np.zeros(arch.n_params - 1))


@pytest.mark.parametrize("kwargs", [dict(obs_mode="pixels"), dict(hidden=0), dict(hidden=2.5)])
def test_bad_architecture(kwargs):
    with pytest.raises(ValueError):
        FFNNArch(**kwargs)


def test_forward_is_the_documented_formula():
    arch = FFNNArch("paper", 6)
    net, flat = _net(arch, seed=3)
    w1, b1, w2, b2 = arch.unflatten(flat)
    obs = np.random.default_rng(4).normal(size=(10, 3))
    expected = np.tanh(np.tanh(obs @ w1.T + b1) @ w2.T + b2)
    np.testing.assert_allclose(net.act(obs), expected, rtol=1e-13, atol=1e-15)
    assert net.act(obs[0]).shape == (3,)
    assert net.act(obs).dtype == np.float64


@pytest.mark.parametrize("arch", ARCHES[:2], ids=ARCH_IDS[:2])
def test_act_is_a_policy_for_the_env(arch):
    env = gym.make("AssistiveArmReach-v0", obs_mode=arch.obs_mode)
    net, _ = _net(arch, seed=5)
    obs, _ = env.reset(seed=0)
    for t in range(300):  # noqa: B007 - t is the episode length after the loop
        action = net.act(obs)
        assert action.shape == (3,) and np.all(np.abs(action) <= 1.0)
        assert env.action_space.contains(action.astype(np.float32))
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    assert t >= 1 and (terminated or truncated)
    assert info["objectives"][0] == t + 1


# --- controller files --------------------------------------------------------------------------------


def test_save_load_round_trip(tmp_path):
    arch = FFNNArch("joints", 5)
    spec = ArmSpec(joints=(DHJoint(0.0, -0.05, np.pi / 2), DHJoint(0.3, 0.0, 0.0), DHJoint(0.25, 0.0, 0.0)), dt=0.04)
    flat = np.random.default_rng(6).normal(size=arch.n_params)
    net = FFNN.from_flat(flat, arch, spec=spec)
    net.meta["label"] = "glass of water"
    path = save_controller(tmp_path / "sub" / "ctrl", net, objectives=[np.float64(41.0), 0.48, 5.65], profile="stability")
    assert path == tmp_path / "sub" / "ctrl.safetensors" and path.is_file()
    loaded = load_controller(path)
    np.testing.assert_array_equal(loaded.get_flat(), flat)
    assert loaded.arch == arch
    assert loaded.spec == spec
    assert loaded.meta == {"label": "glass of water", "objectives": [41.0, 0.48, 5.65], "profile": "stability"}
    json.dumps(loaded.meta)  # JSON-able
    obs = np.random.default_rng(7).normal(size=(4, 12))
    np.testing.assert_array_equal(loaded.act(obs), net.act(obs))
    # default spec; other suffixes get .safetensors appended
    assert save_controller(tmp_path / "b.pt", _net(arch, seed=6)[0]) == tmp_path / "b.pt.safetensors"
    assert load_controller(tmp_path / "b.pt.safetensors").spec == ArmSpec()


def _valid_file(tmp_path) -> Path:
    return save_controller(tmp_path / "valid.safetensors", _net(FFNNArch())[0])


def _rewrite_metadata(path: Path, out: Path, edit) -> Path:
    """Rewrite our JSON header inside a valid safetensors file (format: u64 length, JSON, data)."""
    data = path.read_bytes()
    n = int.from_bytes(data[:8], "little")
    header = json.loads(data[8 : 8 + n])
    ours = json.loads(header["__metadata__"]["assistive_arm_gym"])
    edited = edit(ours)
    header["__metadata__"]["assistive_arm_gym"] = edited.text if isinstance(edited, RawJSON) else json.dumps(edited)
    blob = json.dumps(header).encode()
    out.write_bytes(len(blob).to_bytes(8, "little") + blob + data[8 + n :])
    return out


@dataclass
class RawJSON:
    """Metadata given as text (JSON that ``json.dumps`` itself could not write)."""

    text: str


class _Exploit:
    """Unpickling this runs a shell command that leaves a marker file."""

    marker: Path

    def __init__(self, marker: Path):
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def _write(d: Path, name: str, data: bytes) -> Path:
    (d / name).write_bytes(data)
    return d / name


def _foreign_safetensors(d: Path) -> Path:
    save_file({"w": torch.zeros(3)}, str(d / "plain.safetensors"))
    return d / "plain.safetensors"


DEEP = '{"meta": ' + "[" * 100_000 + "]" * 100_000 + "}"
BAD_FILES = {
    "truncated": (lambda d: _write(d, "t.safetensors", _valid_file(d).read_bytes()[:300]), "not a safetensors controller file"),
    "two_bytes": (lambda d: _write(d, "t.safetensors", b"\x01\x02"), "not a safetensors controller file"),
    "empty": (lambda d: _write(d, "t.safetensors", b""), "not a safetensors controller file"),
    "random_bytes": (
        lambda d: _write(d, "t.safetensors", np.random.default_rng(0).bytes(4096)),
        "not a safetensors controller file",
    ),
    "foreign_safetensors": (_foreign_safetensors, "without assistive_arm_gym metadata"),
    "wrong_arch": (
        lambda d: _rewrite_metadata(
            _valid_file(d), d / "t.safetensors", lambda m: dict(m, arch={"obs_mode": "paper", "hidden": 9})
        ),
        "weights do not match",
    ),
    "bad_obs_mode": (
        lambda d: _rewrite_metadata(
            _valid_file(d), d / "t.safetensors", lambda m: dict(m, arch={"obs_mode": "pixels", "hidden": 8})
        ),
        "metadata is damaged",
    ),
    "no_spec": (
        lambda d: _rewrite_metadata(_valid_file(d), d / "t.safetensors", lambda m: {k: v for k, v in m.items() if k != "spec"}),
        "metadata is damaged",
    ),
    "meta_not_object": (
        lambda d: _rewrite_metadata(_valid_file(d), d / "t.safetensors", lambda m: dict(m, meta=[1, 2])),
        "metadata is damaged",
    ),
    "header_not_object": (lambda d: _rewrite_metadata(_valid_file(d), d / "t.safetensors", lambda m: [m]), "metadata is damaged"),
    "future_format": (
        lambda d: _rewrite_metadata(_valid_file(d), d / "t.safetensors", lambda m: dict(m, format_version=999)),
        "format_version 999; this version reads format_version 1",
    ),
    "hidden_true": (
        lambda d: _rewrite_metadata(_valid_file(d), d / "t.safetensors", lambda m: dict(m, arch={**m["arch"], "hidden": True})),
        "hidden width must be a whole number in 1..4,096",
    ),
    # a small file whose header asks for a billion hidden units: refused before torch allocates 24 GB
    "hidden_huge": (
        lambda d: _rewrite_metadata(_valid_file(d), d / "t.safetensors", lambda m: dict(m, arch={**m["arch"], "hidden": 10**9})),
        "hidden width must be a whole number in 1..4,096, got 1000000000",
    ),
    "header_shapes_lie": (
        lambda d: _rewrite_metadata(_valid_file(d), d / "t.safetensors", lambda m: dict(m, arch={**m["arch"], "hidden": 4000})),
        "weights do not match the architecture",
    ),
    "deep_nesting": (
        lambda d: _rewrite_metadata(_valid_file(d), d / "t.safetensors", lambda m: RawJSON(DEEP)),
        "nested too deep",
    ),
    "nan_weights": (
        lambda d: write_controller(d / "t.safetensors", np.full(FFNNArch().n_params, np.nan), FFNNArch(), ArmSpec()),
        "NaN or infinite",
    ),
    "missing": (lambda d: d / "missing.safetensors", "no such controller file"),
    "directory": (lambda d: d, "no selected.json; is it a finished MOEA run"),  # a directory is a run's pick
}


@pytest.mark.parametrize("make_file, match", list(BAD_FILES.values()), ids=list(BAD_FILES))
def test_bad_controller_files(tmp_path, make_file, match):
    path = make_file(tmp_path)
    with pytest.raises(ControllerFileError, match=match) as info:
        load_controller(path)
    assert isinstance(info.value, ValueError)


def test_a_profile_of_a_missing_run_directory_says_the_directory_is_missing(tmp_path):
    with pytest.raises(ControllerFileError, match="no such run directory"):
        load_controller(tmp_path / "runs" / "nope", profile="glass_of_water")
    _valid_file(tmp_path)
    with pytest.raises(ControllerFileError, match="a profile picks from a run directory, not a controller file"):
        load_controller(next(tmp_path.glob("*.safetensors")), profile="glass_of_water")


@pytest.mark.parametrize("writer", ["pickle", "torch_save"])
def test_malicious_pickle_is_rejected_without_running_it(tmp_path, writer):
    marker = tmp_path / "pwned"
    payload = {"hidden.weight": torch.zeros(8, 3), "x": _Exploit(marker)}
    path = tmp_path / "evil.safetensors"  # the suffix does not make it one
    if writer == "pickle":
        path.write_bytes(pickle.dumps(payload))
    else:
        torch.save(payload, path)
    # the payload really is live: unpickling it would leave the marker
    pickle.loads(pickle.dumps(_Exploit(tmp_path / "control")))
    assert (tmp_path / "control").exists()
    with pytest.raises(ControllerFileError, match="not a safetensors controller file"):
        load_controller(path)
    assert not marker.exists()


# --- the evaluator's batched forward -----------------------------------------------------------------


@pytest.mark.parametrize("dtype, rtol", [(np.float64, 1e-12), (np.float32, 2e-5)])
@pytest.mark.parametrize("arch", ARCHES, ids=ARCH_IDS)
def test_lane_forward_equals_torch_forward(arch, dtype, rtol):
    """``_lane_forward`` with per-lane weights built as evaluate_population builds them
    (unflatten, population axis last, tiled over K tasks: lane = k * P + p)."""
    P, K = 7, 3
    rng = np.random.default_rng(8)
    weights = rng.normal(0.0, 1.5, size=(P, arch.n_params))
    w = arch.unflatten(weights.astype(dtype))
    per_lane = tuple(np.ascontiguousarray(np.tile(np.moveaxis(a, 0, -1), K)) for a in w)
    obs = rng.normal(0.0, 3.0, size=(arch.n_inputs, P * K)).astype(dtype)
    out = _lane_forward(per_lane, obs)
    assert out.shape == (3, P * K) and out.dtype == dtype
    for p in range(P):
        net = FFNN.from_flat(weights[p], arch)
        for k in range(K):
            lane = k * P + p
            expected = net(torch.as_tensor(obs[:, lane].astype(np.float64))).detach().numpy()
            np.testing.assert_allclose(out[:, lane], expected, rtol=rtol, atol=rtol)
