"""diagnosis.mode_estimate.ModeEstimate reads as the list of names it replaces."""
import pickle

import numpy as np
import pytest

from diagnosis.mode_estimate import ModeEstimate, mode_indices

NAMES = ("off", "on", "fault")


@pytest.mark.parametrize("seed", [0, 1])
def test_mode_estimate_equals_the_list_of_names(seed):
    rng = np.random.default_rng(seed)
    idx = rng.integers(-1, len(NAMES), size=200)
    ref = [None if i < 0 else NAMES[i] for i in idx]
    est = ModeEstimate(idx.copy(), NAMES)
    assert len(est) == len(ref) and list(est) == ref and est.tolist() == ref
    assert est == ref and ref == est and not (est != ref)
    assert [est[k] for k in range(len(ref))] == ref and est[-1] == ref[-1]
    assert est[3:50:7] == ref[3:50:7] and est[::-1] == ref[::-1]
    assert (np.asarray(est) == np.array(ref, dtype=object)).all()
    assert (np.array(est, dtype=object) == np.array(ref, dtype=object)).all()
    for v in (None, "off", "on", "fault", "other"):
        assert (v in est) == (v in ref)
    assert est.count("on") == ref.count("on")
    # two estimates over the same names compare their arrays; a changed sample differs
    other = ModeEstimate(idx.copy(), NAMES)
    assert est == other
    idx2 = idx.copy()
    idx2[5] = (idx2[5] + 2) % len(NAMES)
    assert est != ModeEstimate(idx2, NAMES) and est != [*ref[:-1]]
    assert repr(est) == repr(ref)
    back = pickle.loads(pickle.dumps(est))
    assert back == est and back.names == NAMES
    assert (mode_indices(est, NAMES) == idx).all()
    assert (mode_indices(ref, NAMES) == idx).all()
