"""The examples in the sunkit.stats docstrings run and give what they show."""

import doctest
import importlib

import pytest

MODULES = ["sunkit.stats.agreement", "sunkit.stats.intervals", "sunkit.stats.bootstrap", "sunkit.stats.tables"]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples_pass(name):
    result = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS)
    assert result.failed == 0 and result.attempted > 0
