"""The built-in engine is compiled once per machine: a second process loads it
from numba's on-disk cache instead of compiling it again (not a timing test)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numba

import rubbersheet
from rubbersheet.engine import builtin
from rubbersheet.engine.fields import MembraneField
from rubbersheet.engine.simulate import simulate
from rubbersheet.physics import jitcache, speed
from rubbersheet.physics.vehicle import Vehicle

# A tiny simulate in a fresh process; prints numba's cache statistics of the
# entry points it used (one system at rtol 1e-6: DOPRI5; a batch at 1e-9: DOP853 run by run;
# a Schwarzschild geodesic).
SCRIPT = """
import json
from rubbersheet import Membrane
from rubbersheet.engine import builtin
from rubbersheet.engine.fields import MembraneField
from rubbersheet.engine.simulate import simulate
from rubbersheet.physics import jitcache
from rubbersheet.physics.vehicle import Vehicle
field, car = MembraneField(Membrane.preset("paper-flat")), Vehicle.preset("paper-heavy")
simulate(field, [car], [(0.6, 0.0, 1.5)], 0.5, rtol=1e-6, atol=1e-9)
with builtin.lanes_chosen(False):
    simulate(field, [car] * 2, [(0.6, 0.0, 1.5), (0.5, 0.0, 1.4)], 0.5, rtol=1e-9, coupled=False)
import numpy as np
from rubbersheet.spacetime import cached, geodesic, schwarzschild, timelike_velocity
m, x0 = schwarzschild(1.0), np.array([0.0, 20.0, np.pi / 2, 0.0])
geodesic(m, x0, timelike_velocity(m, x0, np.array([0.0, 0.0, 0.045])), (0.0, 50.0))
print(json.dumps({f.__name__: [sum(f.stats.cache_hits.values()), sum(f.stats.cache_misses.values()),
                               str(jitcache.cache_index(f)), jitcache.is_cached(f)]
                  for f in (builtin.dopri_membrane_lone, builtin.dop853_membrane_runs.share, builtin.observe_samples,
                            cached.schwarzschild_integrate, cached.schwarzschild_monitor)}))
"""


def run_script():
    env = {**os.environ, "PYTHONPATH": str(Path(rubbersheet.__file__).parent.parent)}
    done = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, env=env,
                          timeout=900)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1]), done.stderr


def test_a_second_process_loads_the_engine_from_the_disk_cache():
    run_script()  # compiles and stores, unless an earlier process did
    stats, stderr = run_script()
    for name, (hits, misses, index, cached) in stats.items():
        assert misses == 0 and hits >= 1, (name, hits, misses)
        assert Path(index).is_file() and cached, (index, cached)
    assert "compiling" not in stderr


def test_the_numba_internals_the_cache_reads_are_there():
    """physics/jitcache.py reads three names of numba beyond its public API
    (numba is pinned below the next minor version for it). If this fails, a
    new numba moved them: update jitcache and the pin together."""
    from numba.core import caching
    classes = getattr(caching.CacheImpl, "_locator_classes", None)
    assert isinstance(classes, list), "numba.core.caching.CacheImpl._locator_classes is gone"
    assert classes[:3] == [jitcache._UserProvided, jitcache._InTree, jitcache._UserWide]
    index = jitcache.cache_index(builtin.observe_samples)
    assert index is not None, "numba's dispatcher._cache._cache_file._index_path is gone"
    assert index.suffix == ".nbi" and "observe_samples" in index.name
    cache_file = getattr(getattr(builtin.observe_samples, "_cache", None), "_cache_file", None)
    assert callable(getattr(cache_file, "_load_index", None)), \
        "numba's dispatcher._cache._cache_file._load_index is gone"


def test_an_index_written_under_another_source_stamp_is_not_a_cached_entry(monkeypatch):
    """After an edit, or another release installed over this one, the old
    index file stays on disk and numba ignores it: is_cached must too, or a
    batch would choose the lanes and compile them (engine.builtin.batch_for)."""
    field, car = MembraneField(rubbersheet.Membrane.preset("paper-flat")), Vehicle.preset("paper-heavy")
    simulate(field, [car], [(0.6, 0.0, 1.5)], 0.5, rtol=1e-6, atol=1e-9)  # observes its samples: loads or stores
    cache_file = builtin.observe_samples._cache._cache_file
    assert jitcache.is_cached(builtin.observe_samples) and cache_file._index_path
    monkeypatch.setattr(cache_file, "_source_stamp", ("another", "stamp"))
    assert jitcache.cache_index(builtin.observe_samples).is_file()
    assert not jitcache.is_cached(builtin.observe_samples)


def test_an_index_that_cannot_be_read_is_not_a_cached_entry(monkeypatch, tmp_path):
    cache_file = builtin.observe_samples._cache._cache_file
    broken = tmp_path / "broken.nbi"
    broken.write_bytes(b"\x80\x04")  # a pickle cut short
    monkeypatch.setattr(cache_file, "_index_path", str(broken))
    assert not jitcache.is_cached(builtin.observe_samples)


def test_the_builtin_entry_points_are_taken_for_builtin_fields_and_laws():
    field = MembraneField(rubbersheet.Membrane.preset("paper-flat"))
    car = Vehicle.preset("paper-heavy")
    simulate(field, [car], [(0.6, 0.0, 1.5)], 0.2, rtol=1e-6, atol=1e-9,
             speeds=[speed.tilt_controller(0.2, 2.0, 0.1)])
    assert builtin.dopri_membrane_lone.signatures  # the cached entry point (of one car) ran
    assert [speed.builtin_kind(k) for k in speed.BUILT_IN] == list(range(len(speed.BUILTIN_LAWS)))

    @numba.njit
    def user(t, tilt, p):
        return p[0]

    assert speed.builtin_kind(user) == -1
    assert not builtin.covers(field, speed.builtin_kind(user))
    assert builtin.covers(field, speed.builtin_kind(speed.tilt_controlled_speed))


def test_the_cache_stamp_follows_every_compiled_source(tmp_path, monkeypatch):
    # the fingerprint covers the sources of the layers a compiled function may use
    assert jitcache.layer_of(jitcache.PACKAGE / "engine" / "builtin.py") == "engine"
    assert len({jitcache.fingerprint(layer) for layer in jitcache.COMPILED_LAYERS}) == 3
    physics = jitcache.fingerprint("physics")
    before = jitcache.fingerprint()
    assert len(before) == 40
    copy = tmp_path / "pkg"
    for layer in jitcache.COMPILED_LAYERS:
        (copy / layer).mkdir(parents=True)
        for path in (jitcache.PACKAGE / layer).glob("*.py"):
            (copy / layer / path.name).write_bytes(path.read_bytes())
    monkeypatch.setattr(jitcache, "PACKAGE", copy)
    jitcache.fingerprint.cache_clear()
    try:
        assert jitcache.fingerprint() == before
        with open(copy / "engine" / "fields.py", "a") as f:
            f.write("\n# edited\n")
        jitcache.fingerprint.cache_clear()
        assert jitcache.fingerprint() != before
        assert jitcache.fingerprint("physics") == physics  # physics does not use the engine
    finally:
        monkeypatch.undo()
        jitcache.fingerprint.cache_clear()
    assert jitcache.fingerprint() == before


# A cached function of the physics layer, in a fresh process: where its cache
# index is, and numba's statistics.
READ_ONLY_SCRIPT = """
import json
from rubbersheet import Membrane
from rubbersheet.physics import greens, jitcache
greens.bare_height_at(0.5, Membrane.preset("paper-D13.9").sheet)
f = greens.bare_height_at
print(json.dumps([sum(f.stats.cache_hits.values()), sum(f.stats.cache_misses.values()),
                  str(jitcache.cache_index(f))]))
"""


def test_a_read_only_install_caches_in_the_users_cache_folder(tmp_path):
    """Where numba cannot write beside the sources (a system-wide or read-only
    install: here a file stands where each ``__pycache__`` folder would go,
    which binds root too, unlike permissions), the compiled code goes to the
    user's cache folder (XDG_CACHE_HOME), stamped with the sources'
    fingerprint like the in-tree cache, and a second process loads it."""
    import shutil

    site = tmp_path / "site"
    shutil.copytree(Path(rubbersheet.__file__).parent, site / "rubbersheet",
                    ignore=shutil.ignore_patterns("__pycache__"))
    for folder in (site / "rubbersheet").rglob("*"):
        if folder.is_dir():
            (folder / "__pycache__").write_text("not a folder: nothing can be written here\n")
    env = {key: value for key, value in os.environ.items() if key != "NUMBA_CACHE_DIR"}
    env.update(PYTHONPATH=str(site), XDG_CACHE_HOME=str(tmp_path / "user-cache"), PYTHONDONTWRITEBYTECODE="1")

    def run():
        done = subprocess.run([sys.executable, "-c", READ_ONLY_SCRIPT], capture_output=True, text=True,
                              env=env, cwd=tmp_path, timeout=600)
        assert done.returncode == 0, done.stderr
        return json.loads(done.stdout.strip().splitlines()[-1])

    hits, misses, index = run()
    assert (hits, misses) == (0, 1)
    assert Path(index).is_file() and Path(index).is_relative_to(tmp_path / "user-cache"), index
    hits, misses, again = run()
    assert (hits, misses) == (1, 0) and again == index
    with open(site / "rubbersheet" / "physics" / "membrane.py", "a") as source:  # another file of the layer
        source.write("# edited\n")
    assert run()[:2] == [0, 1]  # the fingerprint changed: compiled again
    assert not any(p.is_dir() for p in site.rglob("__pycache__"))


def _tiny_batch_stats():
    """A two-run batch (DOP853, rtol 1e-9) and numba's cache statistics of its entry point."""
    from rubbersheet import Membrane

    field, car = MembraneField(Membrane.preset("paper-flat")), Vehicle.preset("paper-heavy")
    with builtin.lanes_chosen(False):
        simulate(field, [car] * 2, [(0.6, 0.0, 1.5), (0.5, 0.0, 1.4)], 0.5, rtol=1e-9, coupled=False)
    f = builtin.dop853_membrane_runs.share
    return sum(f.stats.cache_hits.values()), sum(f.stats.cache_misses.values())


def test_a_dask_worker_process_loads_the_engine_from_the_disk_cache():
    from distributed import Client, LocalCluster

    _tiny_batch_stats()  # compiles and stores here, unless an earlier process did
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        hits, misses = client.submit(_tiny_batch_stats, pure=False).result(timeout=300)
    assert (hits, misses) == (1, 0)
