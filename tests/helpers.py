"""Assertions shared by the test modules (imported as ``helpers``: pytest puts tests/ on the
path)."""

from __future__ import annotations


def one_error_line(err: str, *needles: str) -> str:
    """``err`` is exactly one line ``ovde: error: ...`` holding every needle, no traceback."""
    assert err.startswith("ovde: error:"), err
    assert err.count("\n") == 1, err
    assert "Traceback" not in err, err
    for n in needles:
        assert n in err, (n, err)
    return err
