"""bench.run_all: every benchmark and study names a module with main(out_dir)."""

from __future__ import annotations

import importlib

import pytest

from bench.run_all import BENCHMARKS, RUNNABLE, STUDIES, main


def test_studies_are_kept_apart_from_benchmarks_and_every_module_has_main() -> None:
    assert not set(STUDIES) & set(BENCHMARKS)
    for module in RUNNABLE.values():
        assert callable(importlib.import_module(module).main), module


def test_an_unknown_name_is_refused() -> None:
    with pytest.raises(SystemExit):
        main(["--only", "segment_qualty"])
