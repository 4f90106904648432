"""bench/outputs_identity.py, the check that a change to the step path keeps every output: a
dump of the FMU compares equal to itself, and `compare` fails on a configuration without losses
that differs (or differs beyond --rtol) but only reports a differing losses.toml one."""

import numpy as np

import outputs_identity as identity
from fmu_helpers import FMU_PATH


def _dumps(tmp_path, lossless_delta, lossy_delta):
    names = np.array(["A", "B"])
    base = {"awd_2x2.toml||0.001": np.array([[1.0, 2.0], [3.0, 4.0]]),
            "losses.toml||0.001": np.array([[5.0, 6.0], [7.0, 8.0]])}  # fmt: skip
    other = {k: v.copy() for k, v in base.items()}
    other["awd_2x2.toml||0.001"][1, 1] += lossless_delta
    other["losses.toml||0.001"][0, 0] += lossy_delta
    a, b = tmp_path / "a.npz", tmp_path / "b.npz"
    np.savez(a, names=names, **base)
    np.savez(b, names=names, **other)
    return str(a), str(b)


def test_compare_fails_only_on_a_lossless_difference(tmp_path, capsys):
    a, b = _dumps(tmp_path, 0.0, 1e-9)
    assert identity.compare(a, b, 0.0) == 0
    assert "info losses.toml" in capsys.readouterr().out
    a, b = _dumps(tmp_path, 4e-12, 0.0)
    assert identity.compare(a, b, 0.0) == 1
    assert identity.compare(a, b, 1e-11) == 0


def test_compare_sees_a_signed_zero(tmp_path):
    a, b = _dumps(tmp_path, 0.0, 0.0)
    d = dict(np.load(b))
    d["awd_2x2.toml||0.001"] = np.array([[1.0, 2.0], [3.0, 0.0]])
    np.savez(a, **{**d, "awd_2x2.toml||0.001": np.array([[1.0, 2.0], [3.0, -0.0]])})
    np.savez(b, **d)
    assert identity.compare(a, b, 0.0) == 1


def test_a_dump_of_the_fmu_equals_itself(tmp_path):
    out = tmp_path / "d.npz"
    identity.dump(str(FMU_PATH), str(out))
    d = np.load(out)
    assert len([k for k in d.files if k != "names"]) == 34
    assert identity.compare(str(out), str(out), 0.0) == 0
