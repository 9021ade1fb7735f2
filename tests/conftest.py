"""Shared fixtures of the tests: the paper's sheets and cars, their fields, a
small two-car scenario, a command-line runner and a temporary output folder.

The default run (``pytest -q``) leaves out the tests marked ``slow``
(convergence orders, fine meshes, long ensembles, the engine's entry points
that only they compile); ``pytest -q -m slow`` runs those (pyproject.toml;
.ci/run runs both).

The tests run in one process per core (pytest-xdist, ``-n auto`` in
pyproject.toml). Before the whole suite's workers start, the engines it uses
compile in as many processes (:func:`pytest_sessionstart`): each worker
would otherwise compile the same ones at once.
"""

import pytest
from support.scenarios import two_cars

DEFAULT_SET_ENGINES = ("observe_samples", "dop853_membrane_lone", "dop853_membrane", "dop853_membrane_runs", "dopri_membrane_lone",
                       "dopri_membrane", "dop853_grid", "schwarzschild_geodesic", "vehicle_geodesic")
"""The targets of ``rubbersheet compile`` the default set runs; the slow set
runs them all (tests/engine/test_entry_points.py and test_lanes.py the other six)."""


def pytest_sessionstart(session):
    """In the controller of a parallel run of the whole suite (no paths, no
    ``-k``), compile the engines its marks select, one process per worker."""
    config = session.config
    workers = getattr(config.option, "numprocesses", None) or 0
    whole_suite = config.args_source is pytest.Config.ArgsSource.TESTPATHS and not config.option.keyword
    if hasattr(config, "workerinput") or workers < 2 or not whole_suite:
        return
    from rubbersheet.api.precompile import compile_engines

    names = None if config.option.markexpr == "slow" else DEFAULT_SET_ENGINES
    reporter = config.pluginmanager.get_plugin("terminalreporter")
    reporter.write_line(f"compiling the engines in {workers} processes: rubbersheet compile "
                        f"{' '.join(names or ['(all)'])}")
    done = compile_engines(names, jobs=workers)
    compiled = [entry for entry in done if entry.compiled]
    reporter.write_line(f"compiled {len(compiled)} of {len(done)} "
                        f"({sum(entry.seconds for entry in compiled):.0f} s in all)")

TWO_CARS = two_cars(5.0)
"""Two coupled cars (heavy and light) on the paper's D = 13.9 cm sheet for 5 s."""


@pytest.fixture(scope="session")
def annulus():
    """The paper's loaded sheet: ``Membrane.preset("paper-D13.9")`` (R = 1.2 m, cap, D = 13.9 cm)."""
    from rubbersheet.physics.membrane import Membrane

    return Membrane.preset("paper-D13.9")


@pytest.fixture(scope="session")
def disc():
    """The paper's sheet without the central load: ``Membrane.preset("paper-flat")``."""
    from rubbersheet.physics.membrane import Membrane

    return Membrane.preset("paper-flat")


@pytest.fixture(scope="session")
def heavy():
    """The paper's heavy car (165 g), ``Vehicle.preset("paper-heavy")``."""
    from rubbersheet.physics.vehicle import Vehicle

    return Vehicle.preset("paper-heavy")


@pytest.fixture(scope="session")
def light():
    """The paper's light car (45 g), ``Vehicle.preset("paper-light")``."""
    from rubbersheet.physics.vehicle import Vehicle

    return Vehicle.preset("paper-light")


@pytest.fixture(scope="session")
def annulus_field(annulus):
    """The engine's field of :func:`annulus` (a built-in field: the cached entry points)."""
    from rubbersheet.engine.fields import MembraneField

    return MembraneField(annulus)


@pytest.fixture(scope="session")
def disc_field(disc):
    """The engine's field of :func:`disc`."""
    from rubbersheet.engine.fields import MembraneField

    return MembraneField(disc)


@pytest.fixture(scope="session")
def two_cars_text():
    """The text of :data:`TWO_CARS`, a scenario file of two coupled cars for 5 s."""
    return TWO_CARS


@pytest.fixture
def two_cars(tmp_path):
    """:data:`TWO_CARS` written to ``two.toml`` in the test's temporary folder (its path)."""
    path = tmp_path / "two.toml"
    path.write_text(TWO_CARS)
    return path


@pytest.fixture
def out_dir(tmp_path):
    """A folder for a command's outputs, ``out`` in the test's temporary folder
    (not created: the commands create their own)."""
    return tmp_path / "out"


@pytest.fixture(scope="session")
def runner():
    """typer's ``CliRunner`` for invoking ``rubbersheet.cli.app`` in this process."""
    from typer.testing import CliRunner

    return CliRunner()
