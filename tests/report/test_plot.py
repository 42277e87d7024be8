"""Figures for papers: one colour and marker per method in every figure and run, integer
iteration ticks, titles that fit, the tables' labels, PNG, PDF or SVG."""

from __future__ import annotations

import pytest
from matplotlib.colors import to_hex
from report_fakes import PAPER_METHODS, register_specs, run_records

import icpi.methods
from icpi.report.plot import convergence_figure, convergence_plot
from icpi.report.style import FormatError, check_format, method_style, row_style
from icpi.report.summary import summarise


def summary_of(cells, iterations=4):
    return summarise(run_records(cells, iterations=iterations), iterations)


def line_styles(fig) -> dict[str, tuple[str, str, str]]:
    """legend label -> (colour, marker, line style) of the first axes' lines."""
    ax = fig.axes[0]
    return {
        line.get_label(): (to_hex(line.get_color()), line.get_marker(), line.get_linestyle())
        for line in ax.get_lines()
        if not line.get_label().startswith("_")
    }


def test_built_in_methods_have_distinct_registered_colours_and_markers():
    styles = {name: method_style(name) for name in icpi.methods.names()}
    paper = [s for name, s in styles.items() if name in icpi.methods.names("paper")]
    assert len({s.color for s in styles.values()}) == len(styles)
    assert len({s.marker for s in paper}) == len(paper)
    assert styles["icpi"].color == icpi.methods.spec("icpi").color == "#D55E00"


def test_a_method_keeps_its_colour_whatever_else_the_run_holds():
    one = summary_of({("lin-knn-20", None, "slide"): [0.1]})
    other = summary_of({("random-shooting", None, "slide"): [0.4],
                        ("icpi", "gpt", "slide"): [0.2],
                        ("lin-knn-20", None, "slide"): [0.1]})  # fmt: skip
    first, second = line_styles(convergence_figure(one)), line_styles(convergence_figure(other))
    assert first["Lin. KNN-20"] == second["Lin. KNN-20"]
    assert first["Lin. KNN-20"][:2] == ("#0072b2", "v")
    assert second["ICPI (gpt)"][:2] == ("#d55e00", "o")


def test_an_unregistered_method_gets_a_colour_from_its_name_alone(monkeypatch):
    first = method_style("my-method")
    assert method_style("my-method") == first
    register_specs(monkeypatch, ("another", "Another", "baseline", None))
    assert method_style("my-method") == first
    registered = icpi.methods.register(
        "mine", label="Mine", group="baseline", factory="x:y", color="#123456", marker="D"
    )
    try:
        assert (method_style("mine").color, method_style("mine").marker) == ("#123456", "D")
    finally:
        icpi.methods.registry._REGISTRY.pop(registered.name)


def test_register_refuses_a_colour_or_marker_it_cannot_draw():
    with pytest.raises(ValueError, match="RRGGBB"):
        icpi.methods.register("bad", label="b", group="baseline", factory="x:y", color="red")
    with pytest.raises(ValueError, match="marker 'Q'"):
        icpi.methods.register("bad", label="b", group="baseline", factory="x:y", marker="Q")
    assert "bad" not in icpi.methods.names()


def test_models_of_one_method_share_its_colour_and_differ_in_line_style():
    models = ["embedded", "openai:gpt-4o"]
    first, second = row_style(("icpi", models[0]), models), row_style(("icpi", models[1]), models)
    assert first.color == second.color and first.marker == second.marker
    assert first.linestyle != second.linestyle


def test_iteration_ticks_are_integers_and_titles_fit_the_figure(monkeypatch):
    register_specs(monkeypatch, *PAPER_METHODS)
    for iterations in (3, 5, 20):
        summary = summary_of({("icpi", "embedded", "slide"): [0.1, 0.2],
                              ("knn-5", None, "slide"): [0.3]}, iterations)  # fmt: skip
        for log in (False, True):
            fig = convergence_figure(summary, log=log)
            fig.canvas.draw()
            ticks = [t for t in fig.axes[0].get_xticks() if 0 <= t <= iterations]
            assert ticks and all(float(t).is_integer() for t in ticks), ticks
            renderer = fig.canvas.get_renderer()
            box = fig.bbox
            texts = [fig._suptitle, fig.axes[0].title, *fig.legends[0].get_texts()]
            for text in texts:
                extent = text.get_window_extent(renderer)
                assert extent.x0 >= box.x0 - 0.5 and extent.x1 <= box.x1 + 0.5, text.get_text()
            assert fig.axes[0].get_title() == "slide (n = 1-2)"
            labels = [t.get_text() for t in fig.legends[0].get_texts()]
            assert labels == ["KNN-5", "ICPI (embedded)"]


@pytest.mark.parametrize(("fmt", "magic"), [("png", b"\x89PNG"), ("pdf", b"%PDF"),
                                             ("svg", b"<?xml")])  # fmt: skip
def test_plots_are_written_in_each_format(tmp_path, fmt, magic):
    summary = summary_of({("knn-5", None, "slide"): [0.3, 0.1]})
    path = convergence_plot(summary, tmp_path / "convergence.png", fmt=fmt)
    assert path.suffix == f".{fmt}" and path.read_bytes().startswith(magic)
    assert check_format(f".{fmt.upper()}") == fmt
    with pytest.raises(FormatError, match="'jpg' is not one of png, pdf, svg"):
        check_format("jpg")
