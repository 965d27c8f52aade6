"""pytest plugin of :mod:`tissuesim.testing`: the ``measured_curve`` fixture.

Enable it in a project's ``conftest.py`` with ``pytest_plugins = ["tissuesim.testing_plugin"]``
(docs/regression-testing.md). It is a module of its own so that :mod:`tissuesim.testing`
imports without pytest installed.
"""

import pytest

from tissuesim import testing


@pytest.fixture
def measured_curve():
    """A factory of the shipped measured curves, SI (:class:`tissuesim.curves.Curve`):
    ``measured_curve("ecoflex-specimens/EF30_0T_A2")``; the names are
    :func:`tissuesim.testing.measured_curve_names`, and each folder's SOURCE.md says where
    its curves come from and under which licence."""
    return testing.measured_curve
