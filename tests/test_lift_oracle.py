"""The LIFT engine reproduces, exactly, the visits recorded before its speed-up (issue 11)."""

from __future__ import annotations

import gzip

import pytest

from .lift_oracle import CASES, STEPS, exit_sequence, oracle_file


@pytest.mark.parametrize("dt", STEPS)
@pytest.mark.parametrize("case", list(CASES))
def test_engine_reproduces_the_recorded_exit_sequence(case, dt, tmp_path):
    expected = gzip.decompress(oracle_file(case, dt).read_bytes()).decode().splitlines()
    got = exit_sequence(case, dt, tmp_path).splitlines()
    assert len(got) == len(expected)
    first = next((i for i, (a, b) in enumerate(zip(got, expected)) if a != b), None)
    assert first is None, f"line {first + 1}: got {got[first]!r}, recorded {expected[first]!r}"
