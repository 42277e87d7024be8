"""The run folder's files against corruption: every bad record or config is one clear error
naming the file, the line and the key; old folders still read."""

from __future__ import annotations

import json
import shutil
import warnings
from pathlib import Path

import pytest
from experiment_fakes import (
    CrashAtMethod,
    FakeLLMMethod,
    FakeTask,
    HalfwayMethod,
    OvershootMethod,
    assert_records_agree,
)
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from icpi.experiments import NumericsWarning, TaskPlan, read_config, read_results, run_benchmark
from icpi.experiments.store import (
    CONFIG_SCHEMA,
    RECORD_FIELDS,
    RECORD_SCHEMA,
    StoreError,
    TruncatedLineWarning,
    check_record,
    dump_line,
)

FORMAT1_RUN = Path(__file__).parent / "data" / "format1-run"
TIMING = ("propose_s", "rollout_s", "time")


def methods():
    return {
        "halfway": HalfwayMethod(),
        "overshoot": OvershootMethod(),
        "fake-llm": FakeLLMMethod(),
        "crash": CrashAtMethod(at=2),
    }


def plans():
    # the format-1 folder's LLM method ran without grammars: constrain "off" (how it reads)
    return [
        TaskPlan(
            task=FakeTask(), methods=methods(), models=("fake",), model_options={"constrain": "off"}
        )
    ]


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    run_benchmark(plans(), instances=[0, 1], iterations=3, out=out)
    return out


def copy(run: Path, tmp_path: Path) -> Path:
    target = tmp_path / "copy"
    shutil.copytree(run, target)
    return target


def rewrite_line(path: Path, number: int, change) -> None:
    lines = path.read_text().splitlines()
    record = json.loads(lines[number - 1])
    change(record)
    lines[number - 1] = json.dumps(record)
    path.write_text("\n".join(lines) + "\n")


def one_line_error(exc: pytest.ExceptionInfo, *needles: str) -> None:
    message = str(exc.value)
    assert "\n" not in message
    for needle in needles:
        assert needle in message, (needle, message)


# ------------------------------------------------------------------------- bad records


@pytest.mark.parametrize(
    ("change", "key", "shown"),
    [
        (lambda r: r.update(instance="abc"), "instance", '"abc"'),
        (lambda r: r.update(iteration=None), "iteration", "null"),
        (lambda r: r.pop("requested_theta"), "requested_theta", "lacks"),
        (lambda r: r.update(instance=-3), "instance", "-3"),
        (lambda r: r.update(iteration=True), "iteration", "true"),
        (lambda r: r.update(cost="0.1"), "cost", '"0.1"'),
        (lambda r: r.update(error=[0.1, None]), "error", "[0.1, null]"),
        (lambda r: r.update(tau=[1, 2]), "tau", "[1, 2]"),
        (lambda r: r.update(failed="no"), "failed", '"no"'),
        (lambda r: r.update(method=""), "method", '""'),
        (lambda r: r.pop("task"), "task", "lacks"),
        (lambda r: r.pop("rollout_clipped"), "rollout_clipped", "lacks"),
    ],
)  # fmt: skip
def test_an_ill_typed_record_names_the_file_line_and_key(run, tmp_path, change, key, shown):
    folder = copy(run, tmp_path)
    path = folder / "results.jsonl"
    rewrite_line(path, 5, change)
    with pytest.raises(StoreError) as err:
        read_results(folder)
    one_line_error(err, str(path), "line 5", repr(key), shown)
    # resume refuses the same way, before touching anything
    before = path.read_bytes()
    with pytest.raises(StoreError, match="line 5"):
        run_benchmark(plans(), instances=[0, 1], iterations=3, out=folder)
    assert path.read_bytes() == before


def test_non_strict_json_and_non_objects_are_refused(run, tmp_path):
    folder = copy(run, tmp_path)
    path = folder / "results.jsonl"
    lines = path.read_text().splitlines()
    for bad, needle in (
        (lines[2].replace('"cost":', '"cost":NaN,"x":', 1), "NaN is not strict JSON"),
        ("[1, 2, 3]", "not a JSON object but list"),
        ('"text"', "not a JSON object but str"),
        ("[" * 100_000, "line 3"),
    ):
        path.write_text("\n".join([*lines[:2], bad, *lines[3:]]) + "\n")
        with pytest.raises(StoreError) as err:
            read_results(folder)
        one_line_error(err, "line 3", needle)


def test_a_record_that_is_fine_except_its_last_line_is_cut_off(run, tmp_path):
    folder = copy(run, tmp_path)
    path = folder / "results.jsonl"
    full = read_results(folder)
    path.write_bytes(path.read_bytes()[:-40])
    with pytest.warns(TruncatedLineWarning):
        assert read_results(folder) == full[:-1]


# ------------------------------------------------------------------------- bad configs


@pytest.mark.parametrize(
    ("config", "needles"),
    [
        ({}, ["lacks key 'tasks'"]),
        ([], ["does not hold a JSON object but list"]),
        ("drop:iterations", ["lacks key 'iterations'"]),
        ("drop:models", ["lacks key 'models'"]),
        ("set:iterations:0", ["key 'iterations' must be int >= 1, got 0"]),
        ("set:instances:[1, \"a\"]", ["key 'instances' must be [int >= 0]"]),
        ("set:tasks:\"fake\"", ["key 'tasks' must be [str]"]),
        ("set:format:9", ["format 9", "newer icpi"]),
    ],
)  # fmt: skip
def test_a_bad_config_names_the_file_and_key(run, tmp_path, config, needles):
    folder = copy(run, tmp_path)
    path = folder / "config.json"
    if isinstance(config, str):
        good = json.loads(path.read_text())
        action, key, *value = config.split(":", 2)
        if action == "drop":
            del good[key]
        else:
            good[key] = json.loads(value[0])
        config = good
    path.write_text(json.dumps(config))
    with pytest.raises(StoreError) as err:
        read_config(folder)
    one_line_error(err, str(path), *needles)
    with pytest.raises(StoreError):
        run_benchmark(plans(), instances=[0, 1], iterations=3, out=folder)


def test_a_config_that_is_not_json_is_refused(run, tmp_path):
    folder = copy(run, tmp_path)
    (folder / "config.json").write_text('{"tasks": ["fake"], ')
    with pytest.raises(StoreError) as err:
        read_config(folder)
    one_line_error(err, "config.json", "not readable JSON")


# ---------------------------------------------------------------------- what was asked


def test_records_say_what_the_method_asked_for(run):
    records = read_results(run)
    for record in records:
        assert tuple(record) == RECORD_FIELDS
    # the method clipped its own 1e308 request: the method's request and its clipping are on
    # top, the rollout got a policy inside the bounds and did not clip it
    (asked,) = [r for r in records if r["method"] == "overshoot" and r["iteration"] == 2
                and r["instance"] == 0]  # fmt: skip
    assert asked["requested_theta"][0] == 1e308 and asked["clipped"]
    assert asked["rollout_requested_theta"] == asked["theta"] and not asked["rollout_clipped"]
    assert asked["theta"][0] == FakeTask.space.high[0]
    # a method that hands an out-of-bounds policy to the task: both clipped
    llm = [r for r in records if r["method"] == "fake-llm" and r["rollout_clipped"]]
    assert llm and all(r["clipped"] and r["requested_theta"] == r["rollout_requested_theta"]
                       for r in llm)  # fmt: skip
    # no clipping anywhere else
    assert all(not r["clipped"] for r in records if r["method"] == "halfway")
    # a failed rollout still records the request
    (failed,) = [r for r in records if r["method"] == "crash" and r["instance"] == 0
                 and r["failed"]]  # fmt: skip
    assert failed["requested_theta"] == [5.0, 5.0] and failed["clipped"]
    assert failed["states"] is None and failed["theta"] == [1.0, 1.0]


def test_a_format1_folder_reads_as_format2(tmp_path):
    old = [json.loads(line) for line in (FORMAT1_RUN / "results.jsonl").read_text().splitlines()]
    assert all("rollout_requested_theta" not in r for r in old)
    records = read_results(FORMAT1_RUN)
    assert len(records) == len(old)
    for before, after in zip(old, records, strict=True):
        assert tuple(after) == RECORD_FIELDS
        assert after["rollout_requested_theta"] == before["requested_theta"]
        assert after["rollout_clipped"] == before["clipped"]
    (asked,) = [r for r in records if r["method"] == "overshoot" and r["iteration"] == 2
                and r["instance"] == 0]  # fmt: skip
    # format 1 hid the 1e308 request (requested = executed, clipped false); the proposal's info
    # still had it
    assert asked["requested_theta"][0] == 1e308 and asked["clipped"]
    config = read_config(FORMAT1_RUN)
    assert config["models"] == ["fake"] and config["options"] == {} and config["format"] == 1
    assert "model" not in config


@pytest.mark.numerics
def test_a_format1_folder_resumes_to_the_records_of_a_new_run(tmp_path, run):
    """The format-1 folder was recorded on another machine (an AVX-512 CPU, numerics unknown
    to its records): it resumes within the task's tolerance and says so."""
    folder = tmp_path / "old"
    shutil.copytree(FORMAT1_RUN, folder)
    path = folder / "results.jsonl"
    lines = path.read_text().splitlines()
    # the run stopped part-way through its episodes
    keep = [line for line in lines if json.loads(line)["instance"] == 0]
    keep += [line for line in lines if json.loads(line)["instance"] == 1][:3]
    path.write_text("\n".join(keep) + "\n")
    with pytest.warns(NumericsWarning, match="unknown"):
        run_benchmark(plans(), instances=[0, 1], iterations=3, out=folder)
    assert path.read_text().splitlines()[: len(keep)] == keep

    def key(r):
        return (r["method"], r["instance"], r["iteration"])

    resumed = sorted(read_results(folder), key=key)
    assert_records_agree(
        resumed, sorted(read_results(run), key=key), FakeTask.outcome_tolerance.atol
    )
    # the old records name no numerics; the new ones this process's; the first new record of
    # each replayed episode notes the replay
    old = {key(json.loads(line)) for line in keep}
    assert all((r["numerics"] is None) == (key(r) in old) for r in resumed)
    notes = [(key(r), r["replay"]) for r in resumed if r["replay"] is not None]
    assert [k for k, _ in notes] == [("halfway", 1, 3)]  # the one partial episode
    note = notes[0][1]
    assert note["iterations"] == 3 and note["recorded_numerics"] == [None]
    assert note["max_difference"]["cost"] <= note["tolerance"] == FakeTask.outcome_tolerance.atol


def test_a_format2_record_reads_as_format3(run):
    (record,) = [r for r in read_results(run) if r["method"] == "halfway"][:1]
    added = ("api", "format", "numerics", "replay")  # the keys format 3 added
    old = {k: v for k, v in record.items() if k not in added}
    upgraded = check_record("x", json.loads(dump_line(old)))
    assert tuple(upgraded) == RECORD_FIELDS
    assert upgraded["numerics"] is None and upgraded["replay"] is None
    assert upgraded["format"] == 3 and upgraded["api"] is None  # a method without a model
    assert {k: v for k, v in upgraded.items() if k not in added} == old


def test_a_format2_folder_reads_its_openai_models_as_raw_completion_and_resumes(tmp_path):
    # before chat existed, openai:MODEL was raw completion; a folder of then must resume with
    # the API it used (openai-text:) and not switch to chat
    raw = "openai-text:m@http://127.0.0.1:9/v1"

    def llm_plans():
        return [TaskPlan(task=FakeTask(), methods={"halfway": HalfwayMethod(),
                                                   "fake-llm": FakeLLMMethod()},
                         models=(raw,), model_options={"constrain": "off"})]  # fmt: skip

    fresh = tmp_path / "fresh"
    run_benchmark(llm_plans(), instances=[0, 1], iterations=3, out=fresh)
    new_records = read_results(fresh)
    assert {r["api"] for r in new_records if r["model"]} == {"completions"}
    assert {r["format"] for r in new_records} == {3}
    # the same folder as format 2 wrote it: "openai:" for the raw model, no api, no format
    old = tmp_path / "old"
    old.mkdir()
    config = json.loads((fresh / "config.json").read_text())
    config |= {"format": 2, "models": ["openai:m@http://127.0.0.1:9/v1"]}
    del config["system"], config["omit_params"]
    (old / "config.json").write_text(json.dumps(config))
    lines = []
    for record in new_records[:5]:  # stopped part-way
        record = {k: v for k, v in record.items()
                  if k not in ("api", "format", "numerics", "replay")}  # fmt: skip
        if record["model"]:
            record["model"] = "openai:m@http://127.0.0.1:9/v1"
        lines.append(dump_line(record))
    (old / "results.jsonl").write_text("".join(line + "\n" for line in lines))
    assert read_config(old)["models"] == [raw]
    assert read_config(old)["system"] is None and read_config(old)["omit_params"] == []
    upgraded = read_results(old)
    assert {r["model"] for r in upgraded if r["model"]} == {raw}
    assert [r["api"] for r in upgraded] == [r["api"] for r in new_records[:5]]
    run_benchmark(llm_plans(), instances=[0, 1], iterations=3, out=old)  # resumes, no mismatch
    assert (old / "results.jsonl").read_text().splitlines()[:5] == lines

    def key(r):
        return (r["method"], r["instance"], r["iteration"])

    assert_records_agree(sorted(read_results(old), key=key), sorted(new_records, key=key), atol=0.0)
    # a format-3 folder's openai: is chat and stays so
    config["format"], config["models"] = 3, ["openai:m@http://127.0.0.1:9/v1"]
    (old / "config.json").write_text(json.dumps(config))
    assert read_config(old)["models"] == ["openai:m@http://127.0.0.1:9/v1"]


def test_the_docstring_tables_come_from_the_schema():
    import icpi.experiments.store as store

    for field in (*RECORD_SCHEMA, *CONFIG_SCHEMA):
        assert f"``{field.name}``" in store.__doc__
        assert field.kind.text in store.__doc__


# ------------------------------------------------------------------- property tests

FINITE = st.floats(allow_nan=False, allow_infinity=False, width=64)
VEC = st.lists(FINITE, min_size=1, max_size=4)

RECORDS = st.fixed_dictionaries(
    {
        "task": st.text(min_size=1, max_size=8),
        "method": st.text(min_size=1, max_size=8),
        "model": st.none() | st.text(min_size=1, max_size=8),
        "instance": st.integers(0, 2**40),
        "iteration": st.integers(0, 100),
        "theta": st.none() | VEC,
        "requested_theta": st.lists(FINITE | st.sampled_from(["nan", "inf", "-inf"]), max_size=4),
        "clipped": st.booleans(),
        "rollout_requested_theta": st.lists(FINITE, max_size=4),
        "rollout_clipped": st.booleans(),
        "cost": st.none() | FINITE,
        "error": st.none() | VEC,
        "goal": VEC,
        "best_cost": st.none() | FINITE,
        "best_iteration": st.none() | st.integers(0, 100),
        "tau": st.dictionaries(st.text(max_size=5), FINITE, max_size=3),
        "failed": st.booleans(),
        "failure": st.none() | st.text(max_size=20),
        "proposal": st.none()
        | st.dictionaries(st.text(max_size=5), FINITE | st.text(), max_size=3),
        "rollout_info": st.none() | st.dictionaries(st.text(max_size=5), st.integers(), max_size=3),
        "states": st.none() | st.lists(VEC, min_size=1, max_size=3),
        "times": st.none() | VEC,
        "api": st.none() | st.sampled_from(["chat", "completions"]),
        "format": st.just(3),
        "numerics": st.none()
        | st.fixed_dictionaries(
            {"id": st.text(min_size=1, max_size=12)},
            optional={"numpy": st.text(max_size=6), "blas": st.lists(st.text(max_size=8))},
        ),
        "replay": st.none() | st.dictionaries(st.text(max_size=5), FINITE, max_size=3),
        "propose_s": st.floats(0, 1e6),
        "rollout_s": st.floats(0, 1e6),
        "time": st.text(max_size=25),
    }
)
#: hypothesis settings of the property tests (tmp_path is shared by the examples: each writes
#: its whole file before reading)
PROPERTY = settings(deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])

#: a value of some JSON type
JSON_VALUES = st.recursive(
    st.none() | st.booleans() | st.integers() | FINITE | st.text(max_size=5),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=3), inner,
                                                                max_size=3),
    max_leaves=6,
)  # fmt: skip


def write_lines(path: Path, lines: list[str]) -> None:
    path.write_text("".join(line + "\n" for line in lines), encoding="utf-8")


@settings(PROPERTY, max_examples=60)
@given(records=st.lists(RECORDS, min_size=1, max_size=4))
def test_valid_records_read_back_as_written(tmp_path, records):
    path = tmp_path / "results.jsonl"
    write_lines(path, [dump_line(r) for r in records])
    assert read_results(path) == [json.loads(dump_line(r)) for r in records]


@settings(PROPERTY, max_examples=150)
@given(
    records=st.lists(RECORDS, min_size=2, max_size=4),
    data=st.data(),
)
def test_a_record_with_one_bad_key_is_one_clear_error(tmp_path, records, data):
    line = data.draw(st.integers(1, len(records) - 1), label="line")  # not the last line
    record = dict(records[line - 1])
    field = data.draw(st.sampled_from(RECORD_SCHEMA), label="field")
    if data.draw(st.booleans(), label="drop"):
        del record[field.name]
    else:
        value = data.draw(JSON_VALUES.filter(lambda v: not field.kind.accepts(v)), label="value")
        record[field.name] = value
    lines = [dump_line(r) for r in records]
    lines[line - 1] = json.dumps(record)
    path = tmp_path / "results.jsonl"
    write_lines(path, lines)
    with pytest.raises(StoreError) as err:
        read_results(path)
    one_line_error(err, str(path), f"line {line}:", repr(field.name))


@settings(PROPERTY, max_examples=150)
@given(junk=st.binary(max_size=60) | JSON_VALUES.map(json.dumps), records=st.lists(RECORDS,
       min_size=1, max_size=3))  # fmt: skip
def test_any_line_is_a_record_or_one_clear_error(tmp_path, junk, records):
    """Whatever bytes stand on a line, the reader returns records or raises StoreError (a
    last line that is no JSON is a cut-off write: dropped with a warning)."""
    path = tmp_path / "results.jsonl"
    lines = [dump_line(r).encode() for r in records]
    junk = junk.encode() if isinstance(junk, str) else junk.replace(b"\n", b" ")
    for position in (0, len(lines)):
        content = b"\n".join([*lines[:position], junk, *lines[position:]]) + b"\n"
        path.write_bytes(content)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", TruncatedLineWarning)
            try:
                got = read_results(path)
            except StoreError as exc:
                assert "\n" not in str(exc) and "line" in str(exc)
                continue
        # accepted: the junk was a valid record, or blank, or a cut-off last line
        assert len(got) in (len(records), len(records) + 1)
        if len(got) == len(records) + 1:
            assert check_record("x", json.loads(junk)) == got[position]


def test_count_records_counts_complete_lines_only(tmp_path):
    from icpi.experiments import count_records

    assert count_records(tmp_path) == 0  # no results yet
    plans = [TaskPlan(task=FakeTask(), methods={"halfway": HalfwayMethod()})]
    run_benchmark(plans, instances=[0], iterations=2, out=tmp_path)
    assert count_records(tmp_path) == 3
    with open(tmp_path / "results.jsonl", "a") as fh:
        fh.write('{"task": "fa')  # a run killed mid-write
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # and no warning about it: the run cuts it off
        assert count_records(tmp_path / "results.jsonl") == 3
