"""The domain kernel is compiled once per installation, into a cache folder outside the source
tree, and a fresh process loads it from there instead of compiling (README "Sample data, speed")."""

import json
import subprocess
import sys
from pathlib import Path

import pipeline

_PROBE = """
import json
from pipeline.model import batch
batch.warm_cache()
stats = batch._integrate.stats
print(json.dumps({"dir": str(batch.kernel_cache_dir()), "path": stats.cache_path,
                  "hits": sum(stats.cache_hits.values()),
                  "misses": sum(stats.cache_misses.values())}))
"""


def _probe(env_extra: dict[str, str] | None = None) -> dict:
    import os

    env = {**os.environ, **(env_extra or {})}
    done = subprocess.run(
        [sys.executable, "-c", _PROBE], capture_output=True, text=True, check=True, env=env
    )
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_a_second_process_loads_the_kernel_from_the_installation_cache():
    _probe()  # compiles if nothing did yet (make install normally has)
    second = _probe()
    package = Path(pipeline.__file__).resolve().parent
    cache_path = Path(second["path"]).resolve()
    assert cache_path.is_relative_to(Path(second["dir"]).resolve())
    assert not cache_path.is_relative_to(package)  # not the package's __pycache__
    assert second["misses"] == 0 and second["hits"] >= 1


def test_numba_cache_dir_overrides_the_location(tmp_path, monkeypatch):
    from pipeline.model import batch

    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    assert batch.kernel_cache_dir() == tmp_path
    monkeypatch.delenv("NUMBA_CACHE_DIR")
    assert batch.kernel_cache_dir() == Path(sys.prefix) / "var/cache/jumplab-numba"
