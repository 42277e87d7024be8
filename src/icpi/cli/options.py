"""Every option and argument of the `icpi` command, declared once: its help is what `--help`
prints. A command names its options by these aliases (``out: RunFolder = None``)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer


def _flags_show_no_value() -> None:
    """typer prints every option's type in the help, ``<bool>`` for flags too, as though
    ``--dry-run true`` were accepted; a flag takes no value, so its help shows none."""
    from typer.core import TyperOption

    shown = TyperOption.display_type_rich
    if getattr(shown, "icpi_flags", False):
        return

    def display_type_rich(self: TyperOption, ctx: typer.Context) -> str | None:
        return None if self.is_flag else shown(self, ctx)

    display_type_rich.icpi_flags = True  # type: ignore[attr-defined]
    TyperOption.display_type_rich = display_type_rich  # type: ignore[method-assign]


_flags_show_no_value()

# Every option, declared once (its help is what `--help` prints), one or two lines each.
# fmt: off
Opt, Arg = typer.Option, typer.Argument
# shared
RunFolder = Annotated[Path | None, Opt(help="Run folder (default: a new ./runs/<timestamp>); "
    "reuse it to resume.")]
ExecutorTimeout = Annotated[float | None, Opt(help="Seconds an executor command may take per "
    "rollout (default 120).")]
RunResults = Annotated[Path, Arg(help="A run folder or its results.jsonl.")]
CacheDir = Annotated[Path | None, Opt(help="Cache directory (default: $ICPI_CACHE_DIR or the user "
    "cache directory).")]
# tasks
TaskCheck = Annotated[str | None, Opt("--check", metavar="[NAME]", help="Check tasks against the "
    "task interface (NAME, comma-separated, or every task when no NAME is given): every missing "
    "or malformed piece in one report; exit status 1 if a task has an error or is incomplete.")]
# benchmark
Tasks = Annotated[list[str] | None, Opt("--task", "-t", help="Tasks to run, comma-separated or "
    "repeated: a name (built in, or an installed plugin's), or MODULE:NAME for a module on the "
    "path.")]
Instances = Annotated[int | None, Opt(help="Held-out instances N, seeds S..S+N-1 (default 3, or "
    "the preset's).")]
Iterations = Annotated[int | None, Opt(help="Iterations K after theta_0 (default 10, or the "
    "preset's).")]
Methods = Annotated[list[str] | None, Opt("--method", "-m", help="Methods to run, comma-separated "
    "or repeated (default: all).")]
Models = Annotated[list[str] | None, Opt(help="LLM spec: embedded (default) | openai:MODEL "
    "(chat) | openai:MODEL@URL | openai-text:MODEL[@URL] (raw completion). Repeat it to run "
    "every LLM method once per model on the same instances.")]
MethodOptions = Annotated[list[str] | None, Opt(help="Method option NAME=VALUE (every method that "
    "has it) or METHOD:NAME=VALUE, read by the option's type; `icpi methods NAME` lists them "
    "(repeatable).")]
Preset = Annotated[str | None, Opt(help="quickstart | paper | ablations; other options override "
    "it.")]
StartPolicies = Annotated[list[str] | None, Opt("--theta0", metavar="[TASK=]V1,V2,V3", help="The "
    "start policy of every episode (iteration 0), for every task of the run or for TASK "
    "(repeatable; default: each task's theta_0, the centre of its bounds; `icpi tasks`). "
    "Recorded in config.json.")]
Datasets = Annotated[list[Path] | None, Opt(help="Dataset file to use for the task it was built "
    "for (repeatable).")]
DryRun = Annotated[bool, Opt("--dry-run", help="Print the rollouts, LLM queries, tokens, cost "
    "and estimated time; run nothing.")]
Workers = Annotated[int, Opt(help="Episodes at once in N worker processes (with --ray: N CPUs of "
    "a local instance, N episodes at once).")]
Ray = Annotated[str | None, Opt(metavar="[ADDRESS]", help="Run episodes as Ray tasks: on the "
    "cluster at ADDRESS (auto, HOST:PORT, ray://HOST:PORT), or on a local Ray instance when no "
    "ADDRESS is given. Needs pip install 'icpi\\[ray]'.")]
Concurrency = Annotated[int, Opt(help="Episodes at once in threads of this process, for endpoint "
    "models (each episode stays sequential).")]
Constrain = Annotated[str | None, Opt(help="Grammar-constrained LLM replies: auto (embedded "
    "model, llama.cpp and vLLM servers; default) | on (refuse a server that cannot) | off.")]
Cache = Annotated[Path | None, Opt(help="Response cache directory (default: $ICPI_CACHE_DIR or "
    "~/.cache/icpi).")]
NoCache = Annotated[bool, Opt("--no-cache", help="Ask the model every time; store no reply.")]
RequestTimeout = Annotated[float | None, Opt(help="Seconds an endpoint request may take before it "
    "is retried (60).")]
RequestRetries = Annotated[int | None, Opt(help="Retries of a failed endpoint request, with "
    "backoff (4).")]
System = Annotated[str | None, Opt(help="System message chat models get before every prompt "
    "(default: none; the prompt is one user message). Recorded in config.json.")]
OmitParams = Annotated[list[str] | None, Opt("--omit-param", help="A request parameter never "
    "sent (temperature, top_p, seed, stop, max_tokens, max_completion_tokens), for models that "
    "refuse it; recorded in config.json (repeatable).")]
Prices = Annotated[list[str] | None, Opt("--price", help="MODEL=IN,OUT: US dollars per million "
    "input and output tokens, e.g. gpt-4o=2.50,10.00, for the cost in the report and the dry "
    "run (repeatable; no price is built in).")]
PricesFile = Annotated[Path | None, Opt("--prices", help="A .toml or .json file of prices: "
    "[MODEL] input = IN, output = OUT (dollars per million tokens).")]
QueryLatency = Annotated[float | None, Opt(help="--dry-run: seconds one endpoint query takes "
    "(default 1.5, a guess).")]
ExecutorCommand = Annotated[str | None, Opt("--executor", help="Real tasks (roll-gc-real, "
    'or your own RealTask): "COMMAND" that executes a rollout, or manual.')]
# the spellings of the first release, kept for one more (hidden; a note names the new one)
OldMethods = Annotated[list[str] | None, Opt("--methods", hidden=True)]
OldSeed = Annotated[int | None, Opt("--seed", hidden=True)]
OldFirstSeed = Annotated[int | None, Opt("--first-seed", hidden=True)]
# report, figure qualitative, show
ReportOut = Annotated[Path | None, Opt(help="Where to save table and plot (default: the run "
    "folder).")]
FigureFormat = Annotated[str, Opt("--format", help="File format of the figures: png | pdf | "
    "svg.")]
Html = Annotated[bool, Opt("--html", help="Also write report.html: tables, plots and "
    "a page per episode with its prompts and replies (self-contained, opens offline).")]
Videos = Annotated[bool, Opt("--videos", help="With --html: render each episode's "
    "best rollout of a simulated task as a video beside report.html (MUJOCO_GL=egl or osmesa).")]
Mlflow = Annotated[str | None, Opt(metavar="[STORE]", help="Log the run to MLflow: config, best "
    "cost per iteration of every episode, tables and plots, into STORE: a folder (default "
    "./mlruns: a local SQLite store and its artifacts) or a tracking URI. Needs pip install "
    "'icpi\\[mlflow]'.")]
EpisodeModel = Annotated[str | None, Opt(help="Model of an LLM method (default: the run's first).")]
FigureOut = Annotated[Path | None, Opt(help="File to write, .png, .pdf or .svg (default: "
    "RUN/qualitative-TASK-METHOD-INSTANCE.png).")]
FigureFrames = Annotated[int, Opt(help="Rendered key frames of the first and best rollouts (0: "
    "none).")]
# render
Fps = Annotated[float, Opt(help="Frames per second of simulated time (real-time playback).")]
Camera = Annotated[str | None, Opt(help="A named camera of the scene (default: the task's).")]
# dataset build, dataset show
BuildOut = Annotated[Path | None, Opt(help="Output .npz (default: TASK.npz in the user data "
    "directory, $ICPI_DATA_DIR, where benchmarks find it; a shipped dataset is rebuilt only with "
    "its path given here).")]
BuildWorkers = Annotated[int, Opt(help="Training instances (hindsight: guides) at once in N worker "
    "processes; the dataset is the same as a serial build's.")]
TrainingInstances = Annotated[int | None, Opt(help="Training instances (default: the builder's).")]
SamplesPerInstance = Annotated[int | None, Opt(help="Examples per instance (default: the "
    "builder's).")]
Builder = Annotated[str | None, Opt(help="brute-force | hindsight (default: the task's; hindsight "
    "for the roll tasks: --instances guides, --samples-per-instance alternatives each).")]
BuildJournal = Annotated[Path | None, Opt(help="hindsight: record every rollout in this "
    "JSON-lines file (resumable).")]
InGoalRegion = Annotated[bool | None, Opt("--in-goal-region/--any-guide", help="hindsight: keep "
    "only guides that end in the task's goal region (default: the task's choice; roll-gc does).")]
DatasetPath = Annotated[Path | None, Arg(help="A dataset .npz file.")]
ShowTask = Annotated[str | None, Opt("--task", "-t", help="Show the dataset TASK uses by default "
    "(shipped, else the user data directory's).")]
# improve, dataset collect
Goal = Annotated[str | None, Opt(help="Goal, task units: U,V pixels for the roll tasks.")]
ImproveExecutor = Annotated[str | None, Opt(help='Real tasks: "COMMAND" that executes a rollout, '
    "or manual.")]
Model = Annotated[str | None, Opt(help="LLM spec: embedded (default), openai:MODEL[@URL] "
    "(chat) or openai-text:MODEL[@URL] (raw completion).")]
Dataset = Annotated[Path | None, Opt(help="Dataset file (default: the task's shipped one).")]
CollectExecutor = Annotated[str, Opt(help='"COMMAND" that executes a rollout on the robot, or '
    "manual.")]
CollectJournal = Annotated[Path | None, Opt(help="Journal of every execution (default: "
    "OUT.journal.jsonl); resumable.")]
KeepInGoalRegion = Annotated[bool, Opt("--in-goal-region", help="Keep only guides that end in the "
    "task's goals.")]
ReexecuteUnfinished = Annotated[bool, Opt("--reexecute-unfinished", help="Real tasks: execute "
    "again a call whose outcome is unknown (icpi stopped while it ran). Default: ask on a "
    "terminal, else refuse.")]
SkipUnfinished = Annotated[bool, Opt("--skip-unfinished", help="Real tasks: do not execute such "
    "a call again (a run records it as failed, ending its episode; a collection draws anew).")]
# methods, cache
MethodName = Annotated[str | None, Arg(help="A method: list its options in full.")]
ModelReplies = Annotated[str | None, Opt(help="Delete only this model's replies (name as `info` "
    "shows).")]
# fmt: on
