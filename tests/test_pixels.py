"""The fast pixel-index helpers give NumPy's and SciPy's own results."""

import numpy as np

from cablesort import pixels


def _masks(rng: np.random.Generator, n: int = 60):
    for t in range(n):
        a = rng.random((int(rng.integers(1, 40)), int(rng.integers(1, 40)))) < rng.random()
        if t % 3 == 1:
            a = np.asfortranarray(a)  # COCO-decoded masks are Fortran-ordered
        if t % 3 == 2:
            a = a[::2, 1::3]  # a strided view
        yield a


def test_nonzero_and_argwhere_match_numpy() -> None:
    rng = np.random.default_rng(5)
    for a in _masks(rng):
        for want, got in zip(np.nonzero(a), pixels.nonzero(a), strict=True):
            assert got.dtype == want.dtype and np.array_equal(got, want)
        want, got = np.argwhere(a), pixels.argwhere(a)
        assert got.shape == want.shape and got.dtype == want.dtype
        assert np.array_equal(got, want)
    empty = np.zeros((4, 5), bool)
    assert pixels.argwhere(empty).shape == (0, 2)


def test_label_boxes_match_find_objects() -> None:
    from scipy import ndimage

    rng = np.random.default_rng(7)
    for a in _masks(rng):
        if not a.size:
            assert pixels.label_boxes(a.astype(np.int32), np.array([1])) == {}
            continue
        lab, n = ndimage.label(a, structure=np.ones((3, 3), bool))
        want = ndimage.find_objects(lab)
        ids = np.arange(1, n + 1)[rng.random(n) < 0.6]
        got = pixels.label_boxes(lab, ids)
        assert sorted(got) == [int(i) for i in ids]
        assert all(got[int(i)] == want[i - 1] for i in ids)
    assert pixels.label_boxes(np.zeros((3, 3), np.int32), np.array([1])) == {}
