"""The numpydoc ``Examples`` of the math layers' public API run as doctests.

Each module below is run with :func:`doctest.testmod` (its examples import what they use), and every
public function it exports carries an example, so that a new function comes with one.
"""

import doctest
import importlib
import inspect

import pytest

MODULES = (
    "boresight.attitude.quaternion",
    "boresight.attitude.mrp",
    "boresight.attitude.kinematics",
    "boresight.attitude.wahba",
    "boresight.smoothing.savgol",
    "boresight.smoothing.spline",
    "boresight.frames.time",
    "boresight.frames.geodesy",
    "boresight.sky.aberration",
)


@pytest.mark.parametrize("name", MODULES)
def test_examples_run(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS, verbose=False, report=True)
    assert result.attempted > 0, f"{name} has no examples"
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples of {name} failed (see above)"


@pytest.mark.parametrize("name", MODULES)
def test_every_public_function_has_an_example(name):
    module = importlib.import_module(name)
    missing = [
        attr
        for attr in module.__all__
        if inspect.isfunction(getattr(module, attr)) and ">>>" not in (getattr(module, attr).__doc__ or "")
    ]
    assert not missing, f"{name}: public functions without an Examples section: {missing}"
