"""Compiled engine: adaptive ODE integration (see :mod:`rubbersheet.engine.dopri`)."""
