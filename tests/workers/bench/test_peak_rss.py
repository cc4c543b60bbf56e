"""The explore bench's peak memory is each run's own: the process's peak is reset as a run starts."""

from __future__ import annotations

import resource
import sys

import pytest

from workers.bench.explore import _peak_rss_mib, _reset_peak_rss

pytestmark = pytest.mark.skipif(sys.platform != "linux", reason="/proc/self/clear_refs is Linux's")


def test_the_peak_of_an_earlier_run_is_not_the_next_ones() -> None:
    block = bytearray(160 << 20)
    block[:: 1 << 12] = b"\x01" * len(block[:: 1 << 12])  # touch every page: 160 MiB resident
    high = _peak_rss_mib(resource.RUSAGE_SELF)
    del block
    assert _reset_peak_rss()
    after = _peak_rss_mib(resource.RUSAGE_SELF)
    assert after < high - 100  # what the process holds now, not the block it let go
