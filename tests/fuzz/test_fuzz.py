"""Mutation fuzzing of every reader of user input: each damaged input reads, with the
numbers it promises finite, or is refused with a PfmocapError — never a traceback of
another kind, never a silent NaN. ``make test`` runs a short, deterministic round
(PFMOCAP_FUZZ_INPUTS, 300 inputs a reader); ``make fuzz`` the long one (10,000 a reader)."""

from __future__ import annotations

import os
import traceback
import warnings

import numpy as np
import pytest

from pfmocap.errors import PfmocapError

from .targets import TARGETS

INPUTS = int(os.environ.get("PFMOCAP_FUZZ_INPUTS", "300"))
SEED = int(os.environ.get("PFMOCAP_FUZZ_SEED", "0"))
LOG = os.environ.get("PFMOCAP_FUZZ_LOG")


@pytest.mark.fuzz
@pytest.mark.parametrize("target", TARGETS, ids=[t.name for t in TARGETS])
def test_damaged_input_is_read_or_refused_cleanly(target, tmp_path, record_property):
    seeds = target.seeds(tmp_path)
    assert seeds and all(seeds)
    for seed in seeds:  # the undamaged seeds read, finite
        assert target.finite(target.read(tmp_path, seed)), target.name
    outcomes = {"read": 0, "refused": 0}
    failures = []
    for k in range(INPUTS):
        rng = np.random.default_rng([SEED, k, len(target.name)])
        try:
            with warnings.catch_warnings():  # absurd numbers overflow on their way to refusal
                warnings.simplefilter("ignore", RuntimeWarning)
                data = target.mutate(seeds[k % len(seeds)], rng)
                result = target.read(tmp_path, data)
        except PfmocapError:
            outcomes["refused"] += 1
            continue
        except Exception as error:  # noqa: BLE001 — any other is the failure looked for
            failures.append(f"input {k}: {type(error).__name__}: {error!s:.200}\n"
                            + "".join(traceback.format_tb(error.__traceback__)[-3:]))
            continue
        outcomes["read"] += 1
        if not target.finite(result):
            failures.append(f"input {k}: read, with NaN or infinite numbers")
    record_property("fuzz", {target.name: outcomes})
    if LOG:  # make fuzz's table
        with open(LOG, "a") as log:
            log.write(f"{INPUTS:7d} inputs {outcomes['read']:6d} read {outcomes['refused']:6d} "
                      f"refused {len(failures):4d} failures  {target.name}\n")
    assert not failures, f"{len(failures)} of {INPUTS} inputs:\n" + "\n".join(failures[:5])


@pytest.mark.fuzz
@pytest.mark.parametrize("target", [t for t in TARGETS if "frames" not in t.name],
                         ids=[t.name for t in TARGETS if "frames" not in t.name])
def test_an_unreadable_file_is_refused_cleanly(target, tmp_path, monkeypatch):
    """Every file under the case folder refuses to be opened for reading (as for a user
    without the permission; root, who runs CI, reads anything, so ``open`` is made to
    refuse): a PfmocapError, not a PermissionError traceback. Pictures and videos are read
    by OpenCV, which does not go through Python's open (an unreadable one is "cannot read
    the image", tested with the session)."""
    import builtins
    import io

    seed = target.seeds(tmp_path)[0]
    target.read(tmp_path, seed)  # the case folder made, readable
    real_open = io.open

    def refusing(file, mode="r", *args, **kwargs):
        reading = not any(flag in mode for flag in "wax+")
        if reading and str(tmp_path) in str(file):
            raise PermissionError(13, "Permission denied", str(file))
        return real_open(file, mode, *args, **kwargs)

    monkeypatch.setattr(builtins, "open", refusing)
    monkeypatch.setattr(io, "open", refusing)
    with pytest.raises(PfmocapError, match="[Pp]ermission denied|cannot|not a readable|"
                                           "not readable"):
        target.read(tmp_path, seed)
