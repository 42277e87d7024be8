"""Shared test setup.

`icpi.tasks` is imported before any test module imports `mujoco`: MuJoCo picks its OpenGL
backend when first imported, and icpi chooses a headless one (MUJOCO_GL) on import of
`icpi.tasks` (see `icpi.tasks.render`).

Property tests (hypothesis): no per-example deadline (the machine is shared and timings are
noisy) and the same examples on every run, so a failure in CI reproduces on a laptop; no
example database is written into the checkout.

No test reads or fills the user's response cache (``$ICPI_CACHE_DIR`` points at a session
folder) or the user's data directory of datasets (``$ICPI_DATA_DIR`` too);
`local_llm_server` starts the embedded model behind a local HTTP server.
"""

from __future__ import annotations

import pytest
from hypothesis import settings

import icpi.tasks  # noqa: F401

settings.register_profile("icpi", deadline=None, derandomize=True, database=None)
settings.load_profile("icpi")


@pytest.fixture(autouse=True, scope="session")
def _private_response_cache(tmp_path_factory):
    """Point ``$ICPI_CACHE_DIR`` at a session folder, so that no test reads or fills the
    user's response cache (a test that needs a cache of its own passes a directory)."""
    mp = pytest.MonkeyPatch()
    mp.setenv("ICPI_CACHE_DIR", str(tmp_path_factory.mktemp("icpi-cache")))
    mp.setenv("ICPI_DATA_DIR", str(tmp_path_factory.mktemp("icpi-data")))
    yield
    mp.undo()


@pytest.fixture(scope="session")
def local_llm_server():
    """Factory: ``local_llm_server(n_parallel=1, threads=None)`` -> a started
    :class:`icpi.llm.local_server.LocalServer` (xllamacpp's HTTP server with the embedded
    model, in a child process), one per setting for the whole session; ``.url`` is its OpenAI
    base URL. Tests using it load the embedded model: mark them ``llm``."""
    from icpi.llm.local_server import LocalServer

    servers: dict[tuple[int, int | None], LocalServer] = {}

    def get(n_parallel: int = 1, threads: int | None = None) -> LocalServer:
        key = (int(n_parallel), threads)
        if key not in servers:
            servers[key] = LocalServer(n_parallel=n_parallel, threads=threads).start()
        return servers[key]

    yield get
    for server in servers.values():
        server.close()
