"""The arm files are generated: regenerating them gives the shipped bytes, `--check` notices a
stale one (`python -m icpi.tasks.arms.generate`)."""

from __future__ import annotations

from importlib import resources

from icpi.tasks.arms import generate


def test_regenerating_the_arm_models_gives_the_shipped_files(tmp_path) -> None:
    assert generate.main(["--out", str(tmp_path)]) == 0
    for name in generate.GENERATORS:
        shipped = resources.files("icpi.tasks").joinpath("arms", name).read_text()
        assert (tmp_path / name).read_text() == shipped, f"arms/{name} is stale"
    assert generate.main(["--check"]) == 0


def test_check_reports_a_stale_model(tmp_path, capsys) -> None:
    generate.main(["--out", str(tmp_path)])
    (tmp_path / "panda.xml").write_text("<mujoco/>")
    assert generate.main(["--check", "--out", str(tmp_path)]) == 1
    assert "panda.xml" in capsys.readouterr().out
