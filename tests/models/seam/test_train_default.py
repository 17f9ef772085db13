"""make train-default's data sets: rendered once, found again by their marker, per generator."""

import json

from models.seam.train_default import ALT_GENERATOR, GENERATOR, _complete, make_set


def test_sets_are_reused_only_when_the_same_generator_drew_them(tmp_path) -> None:
    path = make_set(tmp_path / "alt", 2, 5, alt=True)
    marker = json.loads((path / "seampath_set.json").read_text())
    assert marker["generator"] == ALT_GENERATOR and marker["n"] == 2
    assert _complete(path, 2, 5, None, ALT_GENERATOR)
    assert not _complete(path, 2, 5, None, GENERATOR)  # the wrist renderer's set is another
    assert not _complete(path, 3, 5, None, ALT_GENERATOR)
    stamp = (path / "annotations.json").stat().st_mtime_ns
    make_set(tmp_path / "alt", 2, 5, alt=True)  # complete: not rendered again
    assert (path / "annotations.json").stat().st_mtime_ns == stamp
