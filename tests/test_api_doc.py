"""The examples of docs/api.md run as a doctest (simulate a short run, calibrate from arrays, reconstruct)."""

import doctest
import pathlib

API_DOC = pathlib.Path(__file__).resolve().parents[1] / "docs" / "api.md"


def test_api_doc_examples():
    res = doctest.testfile(
        str(API_DOC),
        module_relative=False,
        optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE,
        report=True,
        verbose=False,
    )
    assert res.attempted > 10
    assert res.failed == 0, f"{res.failed} of {res.attempted} examples of {API_DOC.name} failed (see above)"
