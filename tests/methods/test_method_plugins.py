"""Methods from installed plugins (entry points ``icpi.methods``), and plugins that fail."""

from __future__ import annotations

import sys
import uuid
import warnings
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import icpi.methods  # noqa: E402
from icpi.methods import MethodError  # noqa: E402
from icpi.methods import registry as reg  # noqa: E402
from icpi.tasks import PluginWarning  # noqa: E402
from plugin_site import PluginSite  # noqa: E402

METHOD_SOURCE = """
import icpi.methods
from icpi.methods import Method, Proposal


class Stay(Method):
    def propose(self, task, history, seed):
        return Proposal(theta=history[-1].theta)


icpi.methods.register("{name}", label="Stay", group="baseline",
                      factory=lambda task, dataset, model: Stay())
"""


def test_a_method_plugin_registers_and_a_broken_one_is_one_line(tmp_path, monkeypatch):
    good, bad, empty = (f"{p}_{uuid.uuid4().hex[:8]}" for p in ("stay", "broken", "empty"))
    site = (
        PluginSite(tmp_path)
        .add("stay-method", "0.4", {"icpi.methods": {"stay": good}},
             {f"{good}.py": METHOD_SOURCE.format(name="stay-put")})
        .add("broken-method", "0.1", {"icpi.methods": {"broken": bad}},
             {f"{bad}.py": "raise OSError('license server\\nunreachable')\n"})
        .add("empty-method", "0.2", {"icpi.methods": {"empty": empty}},
             {f"{empty}.py": "x = 1\n"})
    )  # fmt: skip
    site.activate(monkeypatch)
    monkeypatch.setattr(reg, "_REGISTRY", dict(reg._REGISTRY))
    monkeypatch.setattr(reg, "_FAILURES", [])
    monkeypatch.setattr(reg, "_plugins_loaded", False)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        names = icpi.methods.names()
    assert "stay-put" in names and "icpi" in names
    assert icpi.methods.spec("stay-put").source == "stay-method 0.4"
    assert icpi.methods.spec("icpi").source == "icpi"
    messages = [str(w.message) for w in caught if issubclass(w.category, PluginWarning)]
    assert len(messages) == 2 and all("\n" not in m for m in messages)
    assert f"plugin broken-method 0.1 (entry point icpi.methods: broken = {bad}) was not " \
           "loaded: OSError: license server unreachable" in messages  # fmt: skip
    assert any("empty-method 0.2" in m and "registered no method" in m for m in messages)
    with pytest.raises(MethodError, match="unknown method 'broken'.*broken-method 0.1"):
        icpi.methods.spec("broken")
