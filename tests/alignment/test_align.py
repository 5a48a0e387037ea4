"""DTWAligner: warps onto the reference, common phase, reference choice, spec + registry."""

from __future__ import annotations

import numpy as np
import pytest

import lfdkit
from lfdkit.alignment.align import SOURCE_TIME, DTWAligner
from lfdkit.data.demonstration import Dataset, Demonstration


def shape(s):
    """A 2-D path parametrised by progress s in [0, 1]."""
    return np.column_stack([np.sin(2 * np.pi * s) + 2 * s, np.cos(3 * s)])


def warped_demo(name, warp, T, duration, scale=1.0):
    """Demonstration following shape(warp(u)) at uniform times, u in [0, 1]."""
    u = np.linspace(0.0, 1.0, T)
    y = scale * shape(warp(u))
    return Demonstration(name, t=u * duration, channels={"x": y[:, 0], "y": y[:, 1]},
                         attrs={"k": 1}, units={"x": "m", "y": "m", "t": "s"})


def demos():
    return [
        warped_demo("a", lambda u: u, 200, 2.0),
        warped_demo("b", lambda u: u ** 1.6, 260, 3.0),
        warped_demo("c", lambda u: np.sqrt(u), 180, 1.5),
        warped_demo("d", lambda u: 0.5 - 0.5 * np.cos(np.pi * u), 220, 2.5),
    ]


def test_aligned_demos_share_phase_and_match_the_reference():
    ds = demos()
    res = DTWAligner(reference=0).align_with_info(ds, ["x", "y"])
    assert res.reference == 0
    ref = ds[0]
    for d in res.demos:
        np.testing.assert_array_equal(d.t, ref.t)
        np.testing.assert_allclose(d.phase, ref.phase)
        # every demonstration follows the same geometric path: aligned, they coincide with the reference
        err = np.hypot(d["x"] - ref["x"], d["y"] - ref["y"])
        assert np.sqrt(np.mean(err ** 2)) < 0.03
        assert np.all(np.diff(d[SOURCE_TIME]) >= 0)
        assert d.attrs["aligned_to"] == "a" and d.attrs["k"] == 1
    # unaligned (by own phase) they differ a lot
    b = ds[1]
    raw = np.interp(ref.phase, b.phase, b["x"]) - ref["x"]
    assert np.sqrt(np.mean(raw ** 2)) > 0.2
    # the design stacks identical phases: replication
    X, Y = Dataset(res.demos).design(["phase"], ["x", "y"])
    assert np.unique(X[:, 0]).size == len(ref)


def test_source_time_is_the_inverse_warp():
    # demo b reaches progress p at u = p ** (1 / 1.6); the reference at u = p
    ds = demos()
    res = DTWAligner(reference=0).align_with_info(ds, ["x", "y"])
    tau = res.warps[1] / 3.0  # normalised source time of b
    expected = ds[0].phase ** (1 / 1.6)
    inner = slice(10, -10)
    np.testing.assert_allclose(tau[inner], expected[inner], atol=0.03)


def test_medoid_and_median_duration_reference():
    ds = demos()
    al = DTWAligner()
    seqs = [al.sequence(d, ["x", "y"]) for d in ds]
    D = al.pairwise_distances(seqs)
    assert np.allclose(D, D.T) and np.all(np.diag(D) == 0)
    res = al.align_with_info(ds, ["x", "y"])
    assert res.reference == int(np.argmin(D.sum(axis=1)))
    res = DTWAligner(reference="median_duration").align_with_info(ds, ["x", "y"])
    assert ds[res.reference].duration == 2.0  # durations 2, 3, 1.5, 2.5 -> lower median 2.0


def test_tci_aligns_demonstrations_with_different_paths():
    # pick-and-place at different heights (Fig. 6.15): same timing in progress, different geometry
    ds = [warped_demo("low", lambda u: u, 150, 2.0, scale=1.0),
          warped_demo("high", lambda u: u ** 2, 200, 3.0, scale=1.6)]
    res = DTWAligner(distance="tci", reference=0).align_with_info(ds, ["x", "y"])
    # in TCI space both follow progress ~ path length; aligned, "high" is 1.6 x "low"
    low, high = res.demos
    np.testing.assert_allclose(high["x"][5:-5], 1.6 * low["x"][5:-5], atol=0.08)


def test_n_samples_and_channels_default():
    ds = demos()
    out = DTWAligner(n_samples=50).align(ds)
    assert all(len(d) == 50 for d in out)
    np.testing.assert_allclose(out[0].phase, np.linspace(0, 1, 50))
    assert set(out[2].channels) == {"x", "y", SOURCE_TIME}


def test_input_demos_untouched():
    ds = demos()
    before = [d["x"].copy() for d in ds]
    DTWAligner().align(ds, ["x"])
    for d, x in zip(ds, before):
        np.testing.assert_array_equal(d["x"], x)


def test_spec_builds_and_validates():
    al = lfdkit.build("aligner", {"type": "dtw", "distance": "tci", "reference": "median_duration",
                                  "n_samples": 30, "channels": ["x"]})
    assert isinstance(al, DTWAligner)
    assert al.distance == "tci" and al.n_samples == 30 and al.channels == ["x"]
    with pytest.raises(lfdkit.errors.SpecError):
        lfdkit.build("aligner", {"type": "dtw", "distance": "manhattan"})


@pytest.mark.parametrize("kwargs,match", [
    ({"window": 0}, "align.window"), ({"window": -1}, "align.window"), ({"window": 2.5}, "align.window"),
    ({"n_samples": 1}, "align.n_samples"), ({"n_samples": 0}, "align.n_samples"),
    ({"reference": 2.0}, "align.reference"), ({"reference": True}, "align.reference"),
])
def test_bad_settings_are_data_errors_naming_them(kwargs, match):
    from lfdkit.errors import DataError

    with pytest.raises(DataError, match=match):
        DTWAligner(**kwargs).align(demos())


def test_bad_data_errors_name_the_setting():
    from lfdkit.errors import DataError

    with pytest.raises(DataError, match=r"align.reference: index 4 out of range for 4"):
        DTWAligner(reference=4).align(demos())
    with pytest.raises(DataError, match=r"align.channels: demonstration 'a' has no channel or attr 'z'"):
        DTWAligner(channels=["z"]).align(demos())
    still = Demonstration("still", t=np.linspace(0, 1, 30), channels={"x": np.ones(30), "y": np.ones(30)})
    with pytest.raises(DataError, match=r"align.distance 'tci': demonstration 'still' does not move"):
        DTWAligner(distance="tci").align([*demos(), still], ["x", "y"])


def test_two_samples_and_identical_demonstrations():
    two = [Demonstration(n, t=np.array([0.0, d]), channels={"x": np.array([0.0, 1.0])}) for n, d in (("a", 1.0), ("b", 2.0))]
    out = DTWAligner().align(two)
    np.testing.assert_array_equal(out[1][SOURCE_TIME], [0.0, 2.0])
    np.testing.assert_array_equal(out[1]["x"], [0.0, 1.0])
    same = [warped_demo(n, lambda u: u, 50, 1.0) for n in "abc"]
    res = DTWAligner().align_with_info(same)
    np.testing.assert_array_equal(res.distances, 0.0)
    for d in res.demos:
        np.testing.assert_allclose(d["x"], same[0]["x"])


def test_spec_n_samples_must_be_at_least_two():
    with pytest.raises(lfdkit.errors.SpecError, match="n_samples"):
        lfdkit.build("aligner", {"type": "dtw", "n_samples": 1})
    assert lfdkit.build("aligner", {"type": "dtw", "n_samples": 2}).n_samples == 2


# ------------------------------------------------------------- fitted alignment, new demonstrations

@pytest.mark.parametrize("distance", ["euclidean", "tci"])
def test_fit_on_training_demos_places_a_new_one_causally(distance):
    ds = demos()
    fitted = DTWAligner(reference=0, distance=distance).fit(ds[:3], ["x", "y"])
    assert fitted.reference == "a" and [d.name for d in fitted.demos] == ["a", "b", "c"]
    new = ds[3]  # progress 0.5 - 0.5 cos(pi u): the reference "a" has progress u = its phase
    u = np.linspace(0.0, 1.0, len(new))
    truth = 0.5 - 0.5 * np.cos(np.pi * u)
    s = fitted.causal_phase(new)
    assert s.shape == (len(new),) and s[0] == 0.0 and np.all(np.diff(s) >= 0) and s[-1] <= 1.0
    assert np.max(np.abs(s - truth)) < 0.02
    assert np.max(np.abs(new.phase - truth)) > 0.1  # its own phase is far off


def test_causal_phase_of_a_sample_uses_only_the_samples_before_it():
    ds = demos()
    fitted = DTWAligner(reference=0).fit(ds[:3], ["x", "y"])
    new = ds[3]
    s = fitted.causal_phase(new)
    for k in (1, 60, 150):
        changed = {c: v.copy() for c, v in new.channels.items()}
        for v in changed.values():
            v[k:] = v[k:] * -3.0 + 7.0  # a different future from sample k on (the sample itself too)
        s2 = fitted.causal_phase(new.replace(channels=changed))
        np.testing.assert_array_equal(s2[:k + 1], s[:k + 1])
        assert not np.array_equal(s2[k + 1:], s[k + 1:])


def test_fitted_alignment_reports_its_reference_among_the_demos_it_was_given():
    ds = demos()
    a = DTWAligner(reference="medoid").fit(ds[:3], ["x", "y"])
    b = DTWAligner(reference="medoid").align_with_info(ds, ["x", "y"])
    assert a.reference in ("a", "b", "c")
    info = a.info()
    assert info == {"reference": a.reference, "distance": "euclidean", "channels": ["x", "y"]}
    assert len(b.demos) == 4 and len(a.demos) == 3


def test_causal_phase_onto_a_template_of_another_scale():
    """A new demonstration 3 times as large as the reference: with the TCI, its path length so far
    over the reference's runs 3 times ahead; onto a template of its own scale it is placed well."""
    ds = demos()
    fitted = DTWAligner(reference=0, distance="tci").fit(ds[:3], ["x", "y"])
    new = warped_demo("big", lambda u: 0.5 - 0.5 * np.cos(np.pi * u), 220, 2.5, scale=3.0)
    u = np.linspace(0.0, 1.0, len(new))
    truth = 0.5 - 0.5 * np.cos(np.pi * u)
    grid = np.linspace(0.0, 1.0, 200)
    template = (grid, 3.0 * shape(grid))
    onto_template = fitted.causal_phase(new, template)
    onto_reference = fitted.causal_phase(new)
    assert np.max(np.abs(onto_template - truth)) < 0.02
    assert np.max(np.abs(onto_reference - truth)) > 0.3
