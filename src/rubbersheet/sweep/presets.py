"""Built-in sweeps for the paper's figures: ``rubbersheet sweep --preset NAME``.

Each preset is a sweep file (inline base scenario) and a figure drawn from
the sweep's Dataset. ``rubbersheet sweep --list-presets`` lists them.

The two-vehicle presets (``fig7d``, ``fig8f``) are plain two-vehicle
scenarios of the paper's setups ("Attraction and cohesion dynamics in a two
vehicle system", "Controlling cohesion between multiple vehicles").
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..io.presets import TRAILING_MASS, cohesion_vehicles, controller_vehicles, vehicle_table
from ..io.scenario import did_you_mean
from .spec import Sweep, SweepError, parse_sweep

HEAVY_MASS = TRAILING_MASS  # kg, the trailing car of the two-vehicle experiments


@dataclasses.dataclass(frozen=True)
class Preset:
    name: str
    description: str
    text: str
    figure: object  # callable(Dataset) -> matplotlib Figure

    def sweep(self) -> Sweep:
        return parse_sweep(self.text, f"<preset {self.name}>")


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _bound(ds, name="precession_deg"):
    """``name`` where the run reached the end (orbit kept), NaN elsewhere."""
    return ds[name].where(ds.outcome == "running")


def sweep_text(title: str, base: str, axes: str, notes: str = "", measure: str = "") -> str:
    """The text of a sweep file: ``title``, the comment lines ``notes``, the
    inline ``base`` tables, the ``[axes]`` lines and the ``[measure]`` lines
    (left out where empty)."""
    text = f'title = "{title}"\n{notes}\n{base}\n[axes]\n{axes}'
    return text + (f"\n[measure]\n{measure}" if measure else "")


def single_car_base(membrane: str, name: str = "heavy", preset: str = "paper-heavy", speed=0.2, r0=0.6,
                    duration=120.0) -> str:
    """The inline base of a one-car sweep: the car at ``r0``, heading 90 deg,
    on the membrane preset ``membrane``, for ``duration`` seconds."""
    return (f'[base.membrane]\npreset = "{membrane}"\n\n'
            + vehicle_table(name, speed, r0, preset=preset, table="base.vehicle")
            + f"\n[base.run]\nduration = {duration}\n")


def two_car_base(vehicles: str, duration: float) -> str:
    """The inline base of a two-car sweep: the ``vehicles`` tables (from
    :mod:`rubbersheet.io.presets`) on the flat sheet, sampled at 120 Hz."""
    return (f'[base.membrane]\npreset = "paper-flat"\n\n{vehicles}'
            f"\n[base.run]\nduration = {duration}\nsample_rate = 120.0\n")


# ---------------------------------------------------------------- fig 2c

FIG2C = sweep_text(
    "Precession over the initial radius and heading, D = 13.9 cm (paper fig. 2c)",
    single_car_base("paper-D13.9"),
    '"vehicle.0.r0" = {start = 0.2, stop = 1.1, num = 91}\n'
    '"vehicle.0.heading0" = {start = 30.0, stop = 150.0, num = 61}\n')


def _fig2c(ds):
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 4.8), constrained_layout=True)
    prec = _bound(ds).isel(vehicle=0)
    r0, heading = ds["vehicle.0.r0"].values, ds["vehicle.0.heading0"].values
    mesh = ax.pcolormesh(r0, heading, prec.values.T, shading="nearest", cmap="viridis")
    fig.colorbar(mesh, ax=ax, label="precession per radial period (deg; < 0 retrograde)")
    ended = (ds.outcome.isel(vehicle=0) != "running").values.T
    rr, hh = np.meshgrid(r0, heading)
    ax.scatter(rr[ended], hh[ended], s=2, color="0.6", label="hit the cap or the frame")
    ax.set(xlabel="initial radius r0 (m)", ylabel="initial heading theta0 (deg)", title="fig. 2c: D = 13.9 cm")
    ax.legend(loc="lower right", fontsize=8)
    return fig


# ---------------------------------------------------------------- fig 2d

FIG2D = sweep_text(
    "Precession against the initial radius, heading 90 deg, three depressions (paper fig. 2d)",
    single_car_base("paper-D13.9"),
    '"vehicle.0.r0" = {start = 0.2, stop = 1.1, num = 91}\n'
    '"membrane.depression" = [0.053, 0.096, 0.139]\n')


def _fig2d(ds):
    plt = _plt()
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.4), constrained_layout=True)
    r0 = ds["vehicle.0.r0"].values
    for depth, color in zip(ds["membrane.depression"].values, ("tab:blue", "tab:green", "tab:red")):
        d = ds.sel({"membrane.depression": depth}).isel(vehicle=0)
        label = f"D = {100 * depth:.1f} cm"
        left.plot(r0, np.abs(_bound(d).values), color=color, label=label)
        right.plot(r0, d.r_min.where(d.outcome == "running").values, "o", mfc="none", ms=3, color=color,
                   label=f"{label}: r-")
        right.plot(r0, d.r_max.where(d.outcome == "running").values, "+", ms=4, color=color,
                   label=f"{label}: r+")
    left.set(xlabel="initial radius r0 (m)", ylabel="|precession| per radial period (deg)",
             title="fig. 2d: heading 90 deg")
    right.set(xlabel="initial radius r0 (m)", ylabel="turning points (m)", title="r- (o) and r+ (+)")
    for ax in (left, right):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    return fig


# ---------------------------------------------------------------- fig 5

FIG5 = sweep_text(
    "The light car's prograde precession, D = 17 cm (paper fig. 5)",
    single_car_base("paper-D17", "light", "paper-light", speed=0.11, r0=0.69),
    '"vehicle.0.r0" = {start = 0.15, stop = 0.9, num = 76}\n'
    '"vehicle.0.speed" = [0.11, 0.17, 0.2, 0.23, 0.26]\n',
    notes="# The paper's light car ran at 0.11 m/s. With the turning constant from its\n"
          "# geometry the model's light car falls into the cap below about 0.17 m/s, so\n"
          "# the preset spans the speed as well; prograde orbits appear from 0.2 m/s.\n")


def _fig5(ds):
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 4.6), constrained_layout=True)
    r0 = ds["vehicle.0.r0"].values
    for v in ds["vehicle.0.speed"].values:
        d = ds.sel({"vehicle.0.speed": v}).isel(vehicle=0)
        prec = _bound(d).values
        ax.plot(r0, prec, label=f"v = {v:.2f} m/s" + ("" if np.isfinite(prec).any() else " (all hit the cap)"))
    ax.axhline(0, color="black", lw=0.8)
    ax.set(xlabel="initial radius r0 (m)", ylabel="precession per radial period (deg; > 0 prograde)",
           title="fig. 5: light car (45 g), D = 17 cm, heading 90 deg")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return fig


# ---------------------------------------------------------------- fig 7d

FIG7D = sweep_text(
    "Separation at 30 s against the mass ratio m21 (paper fig. 7d)",
    two_car_base(cohesion_vehicles(1.0, "base.vehicle", repr), 30.0),
    f'"vehicle.1.mass" = {{start = {HEAVY_MASS}, stop = {HEAVY_MASS * 1.6!r}, num = 25}}\n'
    '"run.coupled" = [true, false]\n',
    notes="# Both cars at r = 0.6 m, azimuths 0 (trailing) and 45 deg (leading), heading\n"
          "# 90 deg, 0.2 m/s; the trailing car 0.165 kg, the leading car m21 x 0.165 kg,\n"
          "# on the flat sheet; coupled (one membrane) and independent (each car alone).\n",
    measure="separation_times = [30.0]\n")


def _fig7d(ds):
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 4.6), constrained_layout=True)
    m21 = ds["vehicle.1.mass"].values / HEAVY_MASS
    for coupled, style, label in ((True, "o-", "coupled"), (False, "s--", "independent (each car alone)")):
        d = ds.sel({"run.coupled": coupled})
        ax.plot(m21, d.separation.isel(pair=0, separation_time=0).values, style, ms=4, label=label)
        touched = np.isfinite(d.first_contact_time.values)
        if touched.any():
            ax.plot(m21[touched], np.zeros(touched.sum()), "x", color="red",
                    label=f"{label}: contact before 30 s")
    ax.set(xlabel="mass ratio m21 = m2 / m1", ylabel="separation at 30 s (m)",
           title="fig. 7d: two cars on the flat sheet")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return fig


# ---------------------------------------------------------------- fig 8f

FIG8F = sweep_text(
    "Margin against the controller gain A (paper fig. 8f)",
    two_car_base(controller_vehicles(0.0, table="base.vehicle", number=repr, passive_mass=None), 60.0),
    '"vehicle.0.controller.gain" = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0]\n',
    notes="# The tilt-controlled leading car (0.18 kg, v0 = 0.15 m/s, gamma0 = 15 deg) at\n"
          "# r = 0.6 m, azimuth 45 deg; the passive trailing car (0.165 kg, 0.11 m/s) at\n"
          "# r = 0.4 m, azimuth 0; both heading 90 deg, on the flat sheet.\n")


def _fig8f(ds):
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 4.6), constrained_layout=True)
    gain = ds["vehicle.0.controller.gain"].values
    reach = ds.min_separation.isel(pair=0) - ds.margin.isel(pair=0)   # the two radii
    ratio = (ds.min_separation.isel(pair=0) / reach).values
    ax.plot(gain, ratio, "o-", label="b / (a1 + a2)")
    touched = np.isfinite(ds.first_contact_time.values)
    if touched.any():
        ax.plot(gain[touched], ratio[touched], "x", color="red", ms=8, label="contact")
    top = np.nanmax(ratio) if np.isfinite(ratio).any() else 1.0
    ax.set_ylim(0.0, max(1.5, 1.1 * top))
    ax.axhline(1.0, color="black", lw=0.8, ls="--", label="touching")
    ax.set(xlabel="controller gain A", ylabel="closest approach b / (a1 + a2)",
           title="fig. 8f: margin of the controlled car")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return fig


PRESETS = {p.name: p for p in (
    Preset("fig2c", "precession map over r0 (0.2-1.1 m) and heading0 (30-150 deg), D = 13.9 cm; 5551 runs",
           FIG2C, _fig2c),
    Preset("fig2d", "precession against r0 at heading 90 deg for D = 5.3, 9.6, 13.9 cm; 273 runs", FIG2D, _fig2d),
    Preset("fig5", "the light car's prograde precession against r0 and speed, D = 17 cm; 380 runs", FIG5, _fig5),
    Preset("fig7d", "separation at 30 s against m21 in [1, 1.6], coupled and independent; 50 runs", FIG7D, _fig7d),
    Preset("fig8f", "margin b against the controller gain A in [0, 8]; 9 runs", FIG8F, _fig8f),
)}


def preset(name: str) -> Preset:
    if name not in PRESETS:
        raise SweepError(f"--preset = {name!r} is not allowed: choose one of {', '.join(PRESETS)} "
                         "(rubbersheet sweep --list-presets)" + did_you_mean(name, PRESETS))
    return PRESETS[name]
