"""`tendax.string.sweep(devices=...)`: members split over several JAX CPU devices.

The CPU device count is fixed when jax's backend starts, so the two-device checks run
in a subprocess that sets `jax_num_cpu_devices` first (and x64, as conftest does).
"""

import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from tendax._internal._devices import deal, resolve_devices

TWO_DEVICES = textwrap.dedent(
    """
    import jax
    jax.config.update("jax_num_cpu_devices", 2)
    jax.config.update("jax_enable_x64", True)
    jax.config.update("jax_numpy_rank_promotion", "raise")
    import numpy as np
    import tendax.string as S

    assert len(jax.devices()) == 2, jax.devices()
    kw = dict(n_periods=2, n_transient=1, samples_per_period=4)
    freqs = [1.0, 0.5, 2.0]  # 3 members on 2 devices: one padded slot, unsorted input
    params = S.StringParams(E=[1.5e7, 2.5e7])  # 6 members: parameter-set major
    for p in (S.StringParams(), params):
        one = S.sweep(p, freqs, devices=1, **kw)
        two = S.sweep(p, freqs, **kw)  # devices=None: both CPU devices
        assert two.ys.shape == one.ys.shape and two.poincare.shape == one.poincare.shape
        # The save times are exact functions of each member's frequency: the results
        # come back in the caller's order.
        np.testing.assert_array_equal(np.asarray(two.ts), np.asarray(one.ts))
        np.testing.assert_array_equal(np.asarray(two.freqs), np.asarray(one.freqs))
        assert bool(np.all(np.asarray(two.result == one.result)))
        amp = np.max(np.abs(np.asarray(one.ys)[..., :2]), axis=(-2, -1), keepdims=True)
        err = np.max(np.abs(np.asarray(two.ys) - np.asarray(one.ys))[..., :2] / amp)
        assert err < 1e-6, err
        # On the default device: usable with the caller's arrays.
        assert two.ys.devices() == {jax.devices()[0]}
        _ = two.ys[(0,) * (two.ys.ndim - 1)] + jax.device_put(np.ones(4), jax.devices()[0])
    try:
        S.sweep(S.StringParams(), freqs, devices=3, **kw)
    except ValueError as err:
        assert "jax_num_cpu_devices" in str(err), err
    else:
        raise AssertionError("devices=3 of 2 did not raise")
    print("ok", np.asarray(two.num_steps).tolist())
    """
)


def test_sweep_on_two_cpu_devices_matches_one_device():
    env = dict(os.environ, MPLBACKEND="Agg")
    env.pop("XLA_FLAGS", None)
    done = subprocess.run(
        [sys.executable, "-c", TWO_DEVICES], env=env, capture_output=True, text=True, timeout=900
    )
    assert done.returncode == 0, done.stderr[-3000:]
    assert done.stdout.startswith("ok"), done.stdout


def test_deal_balances_sorted_members_and_inverts():
    keys = np.array([3.0, 0.5, 2.0, 1.0, 2.5])
    layout, inverse = deal(keys, 2)
    assert layout.size == 6  # padded to a multiple of 2
    blocks = layout.reshape(2, 3)
    # Round-robin over the sorted keys: device 0 gets ranks 0, 2, 4; device 1 ranks 1, 3
    # and a copy of one of its own members.
    assert sorted(keys[blocks[0]]) == [0.5, 2.0, 3.0]
    assert sorted(set(keys[blocks[1]])) == [1.0, 2.5]
    np.testing.assert_array_equal(layout[inverse], np.arange(5))
    layout, inverse = deal(keys, 1)
    np.testing.assert_array_equal(keys[layout], np.sort(keys))
    np.testing.assert_array_equal(layout[inverse], np.arange(5))


def test_resolve_devices_checks_its_argument():
    import jax

    assert resolve_devices(None) == tuple(jax.local_devices())
    assert resolve_devices(1) == tuple(jax.local_devices()[:1])
    assert resolve_devices(jax.local_devices()[:1]) == tuple(jax.local_devices()[:1])
    with pytest.raises(ValueError, match="jax_num_cpu_devices"):
        resolve_devices(len(jax.local_devices()) + 1)
    with pytest.raises(ValueError, match="empty"):
        resolve_devices([])
