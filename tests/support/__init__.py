"""Helpers shared by test modules in several folders (not test modules).

Importable as ``support.<module>`` from any test: pyproject.toml puts tests/
on the path ([tool.pytest.ini_options] pythonpath)."""
