"""Run every command that README.md and docs/*.md list, as written, on this (headless) machine.

    .venv/bin/python scripts/check_doc_commands.py            # run them all (CI: .ci/run)
    .venv/bin/python scripts/check_doc_commands.py --list     # each command and how it is run
    .venv/bin/python scripts/check_doc_commands.py --only docs/real-systems.md

What is run. Every fenced code block marked ``bash``, ``sh``, ``shell`` or ``python`` in
`DOCS`; a ``toml`` (``yaml``, ``ini``) block whose first line names a file (``# prices.toml:
...``) is written to that file, in page order, as a reader would save it. A shell block is
split into commands: one per line, a line ending in ``\\`` continued on the next, a
``for``/``while``/``until``/``if``/``case`` line continued through its
``done``/``fi``/``esac``; ``# comments`` and blank lines are dropped. A python block is one
program. The commands of one file run in order in one temporary folder (a later command may use
what an earlier one wrote, as a reader following the page would), each in a fresh ``bash`` with
the checkout's ``.venv/bin`` first on the PATH, after the lines its page's earlier commands
carry (what they leave in a reader's shell): a command that only sets a variable
(``EX="..."``, ``export NAME=...``), and a rule's ``carry`` line (an example plugin's
``pip install -e``, installed into the page's folder: its ``PYTHONPATH``). Pages are
independent, so two run at once (``--jobs``; every timeout is multiplied by it), and each
page's lines are printed together when it ends.

The environment is a headless machine's, as CI's: ``MUJOCO_GL`` and ``DISPLAY`` are unset (a
command that needs a display fails here as it would there); ``ICPI_CACHE_DIR`` is a folder of
the run (no reply from the user's cache is reused); ``OPENAI_BASE_URL`` points at a stub
OpenAI-compatible server on 127.0.0.1 that answers every completion with three small numbers
(there is no internet; ``openai:MODEL`` specs work unchanged), ``OPENAI_API_KEY`` is a dummy.

How each command is run: the first rule of `RULES` whose ``match`` (a regex, searched in the
command as written) matches decides: ``skip`` it (with the reason), or run it after the rule's
``replace`` pairs (regex, replacement; ``{repo}`` is the checkout, ``{here}`` the page's
temporary folder) and with its ``append`` text added. The substitutions of `EVERYWHERE` apply to
every command first (paths of the checkout's own scripts and examples; a reader's scratch files
in ``/tmp/`` go into the page's folder). A command that no rule matches runs exactly as written.
A command that reads as run exactly like one that ran before (on another page, after the same
carried lines) is not run again, unless it names the page's folder (the page's later commands
read what it writes there). Rules exist for four reasons only, each said in its ``why``: the
command needs what this machine has not (a Ray cluster, a robot, a person at the keyboard); it
is long (the paper's protocol, a dataset build): then it runs with tiny arguments; it would
write into the checkout or outside the page's folder (a shipped dataset, the user data
directory, a script that runs in the checkout, an editable install): then it writes under
``{here}``; or another page's command runs it as its own last step (README's quickstart
script ends in docs/benchmarks.md's quickstart run): then it is skipped, naming that command.
Nothing a command writes lands in the checkout (besides ``.venv``, which setup builds).

Adding a command to the docs: nothing to do if it runs in under `TIMEOUT_S` seconds as
written (on 2 idle cores; ``--timeout-scale`` stretches every limit on a busy machine).
Otherwise add a rule (most specific first). A failure names the file, the line and the
command, and prints the command as run and the end of its output.
"""

from __future__ import annotations

import argparse
import glob
import hashlib
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
import tomllib
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
#: the pages whose commands are run, relative to the checkout
DOCS = ("README.md", "docs/*.md")
SHELL_LANGUAGES = ("bash", "sh", "shell")
PYTHON_LANGUAGES = ("python",)
#: blocks of these languages whose first line is a comment naming a file (``# prices.toml: ...``)
#: are that file: it is written into the page's folder, where the page's commands read it
FILE_LANGUAGES = ("toml", "yaml", "ini")
#: seconds a command may take unless its rule says otherwise
TIMEOUT_S = 180.0
#: lines of a failed command's output that are printed
TAIL_LINES = 40
#: the tiny arguments of a benchmark: one instance, one iteration (every method proposes once)
TINY_RUN = "--instances 1 --iterations 1"


@dataclass(frozen=True)
class Rule:
    """How the commands that `match` matches are run (module docstring)."""

    match: str
    why: str
    skip: bool = False
    replace: tuple[tuple[str, str], ...] = ()
    append: str = ""
    timeout: float = TIMEOUT_S
    #: a shell line the page's later commands run after: what the command as written leaves
    #: in the reader's shell (``export PYTHONPATH=...`` for an install into the page's folder)
    carry: str = ""


#: applied to every command, in order: the checkout's own files, reached from the temporary
#: folder the commands run in, and a reader's scratch files in /tmp, kept in that folder
EVERYWHERE: tuple[tuple[str, str], ...] = (
    (r"(^|[\s;=])(benchmarks|scripts|examples)/", r"\1{repo}/\2/"),
    (r"(^|[\s=])/tmp/", r"\1{here}/"),
    (r"(^|\s)source \.venv/", r"\1source {repo}/.venv/"),
    (r"(^|[\s;=])\.venv/bin/", r"\1{repo}/.venv/bin/"),
    # the reader's robot (docs/real-systems.md): the simulated executor stands in for it
    (r'"python my_robot\.py"', '"python -m icpi.tasks.real.executor_sim"'),
)

#: first match wins; most specific first
RULES: tuple[Rule, ...] = (
    # -- needs what a CI machine has not
    Rule(
        r"^bash \S*scripts/test\.sh",
        "CI's own test command: this checker runs beside it",
        skip=True,
    ),
    Rule(r"--ray (auto|ray://)", "needs a running Ray cluster at that address", skip=True),
    Rule(r"--executor manual", "interactive: a person types each outcome", skip=True),
    Rule(
        r"^from icpi\.tasks\.real\.task import RealTask\n",
        "a fragment of examples/throw/icpi_throw/real.py (POLICY_SPACE, THETA_0 and ThrowTask "
        "are the module's); docs/your-own-task.md's commands load the whole module",
        skip=True,
    ),
    Rule(r"(^|\s)\.\.\.(\s|$)", "options elided on the page (`...`)", skip=True),
    Rule(
        r"^(vllm|ollama|llama-server) ",
        "a model server this machine has not (nor the model it would download)",
        skip=True,
    ),
    Rule(
        r"^python -m icpi\.llm\.local_server",
        "a server that runs until it is stopped; tests/experiments/test_chat_local_server.py "
        "starts it and asks it through both APIs",
        skip=True,
    ),
    Rule(
        r"@http://127\.0\.0\.1:(8000|8080|11434)/",
        "asks the local server the page starts just before, which is not run here",
        skip=True,
    ),
    Rule(
        r"^icpi\.methods\.register\(",
        "a fragment: `build` is the reader's own factory",
        skip=True,
    ),
    Rule(
        r"^icpi report runs/table1 --html --videos",
        "a video of every episode of the page's Table 1 run, 56 of them (minutes); README.md's "
        "`icpi report runs/mine --html --videos` runs the same on a run of 4 episodes",
        skip=True,
    ),
    Rule(
        r"^pip install -e examples/[\w-]+$",
        "an editable install writes into the checkout (egg-info) and into the checkout's .venv: "
        "the example is installed as pip installs it (its packages, its metadata and entry "
        "points from its pyproject.toml) into the page's folder, on the PYTHONPATH of the "
        "page's later commands",
        replace=(
            (
                r"^pip install -e (\S+)$",
                r"python {repo}/scripts/check_doc_commands.py --install \1 {here}/site",
            ),
        ),
        carry="export PYTHONPATH={here}/site${PYTHONPATH:+:$PYTHONPATH}",
    ),
    # -- long: run with tiny arguments
    Rule(
        r"scripts/quickstart\.sh",
        "the main job (minutes): one instance, one iteration (arguments go to icpi benchmark), "
        "written in the page's temporary folder (the script runs in the checkout)",
        append=f" {TINY_RUN} --out {{here}}/quickstart",
        timeout=420,
    ),
    Rule(
        r"^import icpi\.tasks, icpi\.methods, icpi\.llm\n",
        "README's layers from Python: five ICPI proposals on the embedded model (a minute on "
        "a busy machine): one",
        replace=((r"range\(5\)", "range(1)"),),
    ),
    Rule(
        r"^icpi dataset build .*--out (?!src/)",
        "a dataset build (minutes): 2 instances x 2 samples",
        append=" --instances 2 --samples-per-instance 2",
    ),
    Rule(
        r"^icpi dataset build",
        "a dataset build (minutes), and it would write into the user data directory: 2 "
        "instances x 2 samples, written here",
        append=" --instances 2 --samples-per-instance 2 --out built.npz",
    ),
    Rule(
        r"^icpi dataset collect",
        "30 x 10 robot executions: 2 guides x 2 alternatives",
        replace=((r"--guides \d+", "--guides 2"), (r"--alternatives \d+", "--alternatives 2")),
    ),
    Rule(
        r"^icpi improve .*--iterations [1-9][0-9]",
        "10 or more live iterations: one",
        replace=((r"--iterations \d+", "--iterations 1"),),
    ),
    Rule(
        r"^icpi benchmark --preset paper .*--out runs/table1",
        "Table 1's protocol (days): two tasks, 4 instances (the figures below use instance 3 and "
        "rope-swing-gc), one iteration",
        append=" --task slide,rope-swing-gc --instances 4 --iterations 1",
        timeout=420,
    ),
    Rule(
        r"^icpi benchmark --preset (paper|ablations)(?!.*--dry-run)",
        "the paper's protocol (days): one task, one instance, one iteration; two workers at most",
        replace=((r"--workers \d+", "--workers 2"),),
        append=f" --task slide {TINY_RUN}",
        timeout=300,
    ),
    Rule(
        r"^icpi benchmark --preset quickstart$",
        "README.md's `bash scripts/quickstart.sh` ends in this very command (after setup), "
        "which README.md's check runs with tiny arguments",
        skip=True,
    ),
    Rule(
        r"^icpi benchmark --task rope-swing --task rope-swing-gc --instances",
        "both rope tasks with every default method (3 minutes on a busy machine: rope rollouts, "
        "and four LLM methods' prompts of rope examples on the embedded model): one instance, "
        "one iteration, a dataset method and ICPI",
        replace=((r"--instances \d+", ""), (r"--iterations \d+", "")),
        append=f" --method lin-knn-20,icpi {TINY_RUN}",
        timeout=300,
    ),
    Rule(
        r"^icpi benchmark (?!--out \S+$)(?!.*--dry-run)",
        "N x K episodes (minutes to hours): one instance, one iteration",
        replace=((r"--instances \d+", ""), (r"--iterations \d+", "")),
        append=f" {TINY_RUN}",
        timeout=300,
    ),
    Rule(
        r"^for t in .* icpi benchmark ",
        "Table 1's baselines at N = 100 (hours): one instance, one iteration",
        replace=((r"--instances \d+", "--instances 1"), (r"--iterations \d+", "--iterations 1")),
        timeout=300,
    ),
    Rule(
        r"^icpi show .*--(instance|iteration) \d+",
        "the run it shows is one of the page's tiny runs (instances from 0, one iteration): "
        "instance 0, iteration 1",
        replace=((r"--instance \d+", "--instance 0"), (r"--iteration \d+", "--iteration 1")),
    ),
    Rule(
        r"benchmarks/numerics_spread\.py record .*--stride \d+",
        "every 5th example of every shipped dataset, 78 rollouts per task (minutes): every 60th",
        replace=((r"--stride \d+", "--stride 60"),),
    ),
    Rule(
        r"benchmarks/policy_box\.py --samples \d+",
        "200 draws per task (minutes): 2",
        replace=((r"--samples \d+", "--samples 2"),),
    ),
    Rule(
        r"benchmarks/rollout_speed\.py$",
        "20 rollouts x 3 timings per task: 2 x 1",
        append=" --rollouts 2 --repeats 1",
    ),
    Rule(
        r"benchmarks/llm_speed\.py$",
        "5 ICPI proposals on the embedded model, in icpi and bare: one",
        append=" --iterations 1",
        timeout=300,
    ),
)


@dataclass(frozen=True)
class Command:
    """One command of a page: where it is, its language and its text as written."""

    file: str
    line: int
    language: str
    text: str

    @property
    def where(self) -> str:
        return f"{self.file}:{self.line}"


# ---------------------------------------------------------------------------- extraction


def extract(path: Path, name: str | None = None) -> list[Command]:
    """The commands of one Markdown file (module docstring), with their first line numbers."""
    name = name or str(path)
    commands: list[Command] = []
    language: str | None = None
    block: list[tuple[int, str]] = []
    for number, line in enumerate(path.read_text().splitlines(), start=1):
        fence = re.match(r"^\s*```\s*([\w+-]*)", line)
        if fence and language is None:
            language = fence.group(1).lower() or "text"
            block = []
        elif fence:
            if language in SHELL_LANGUAGES:
                commands += _shell_commands(name, block, language)
            elif language in PYTHON_LANGUAGES and block:
                text = "\n".join(text for _, text in block).strip("\n")
                commands.append(Command(name, block[0][0], language, text))
            elif language in FILE_LANGUAGES and block and file_name(block[0][1]):
                text = "\n".join(text for _, text in block).strip("\n") + "\n"
                commands.append(Command(name, block[0][0], "file", text))
            language = None
        elif language is not None:
            block.append((number, line))
    return commands


def file_name(first_line: str) -> str | None:
    """The file a data block is, from its first line ``# NAME.EXT: ...`` (None: not a file)."""
    found = re.match(r"^\s*#\s*([\w.-]+\.\w+)\s*:", first_line)
    return found.group(1) if found else None


_OPENERS = re.compile(r"^(for|while|until|if|case)\b")
_CLOSERS = re.compile(r"(^|[;\s])(done|fi|esac)\s*$")


def _shell_commands(name: str, block: list[tuple[int, str]], language: str) -> list[Command]:
    # logical lines: a line ending in a backslash goes on with the next one
    logical: list[tuple[int, str]] = []
    pending: list[str] = []
    first = 0
    for number, raw in block:
        line = strip_comment(raw).strip()
        if not pending:
            if not line:
                continue
            first = number
        continued = line.endswith("\\")
        pending.append(line[:-1].rstrip() if continued else line)
        if not continued:
            logical.append((first, " ".join(p for p in pending if p)))
            pending = []
    if pending:
        logical.append((first, " ".join(p for p in pending if p)))
    # commands: a compound command (for ... done) goes on through its closing word
    commands: list[Command] = []
    depth = 0
    text = ""
    for number, line in logical:
        if not text:
            first, text = number, line
        else:  # inside a compound command: bash takes "do x", "x; done"
            text += (" " if re.search(r"(^|\s)(do|then|else|in)$", text) else "; ") + line
        depth += bool(_OPENERS.match(line)) - bool(_CLOSERS.search(line))
        if depth <= 0:
            commands.append(Command(name, first, language, text))
            text, depth = "", 0
    if text:
        commands.append(Command(name, first, language, text))
    return commands


def strip_comment(line: str) -> str:
    """`line` without a trailing ``# comment`` (a ``#`` that starts a word outside quotes)."""
    quote = None
    for i, char in enumerate(line):
        if quote:
            if char == quote:
                quote = None
        elif char in "'\"":
            quote = char
        elif char == "#" and (i == 0 or line[i - 1].isspace()):
            return line[:i]
    return line


def commands_of(repo: Path = REPO, docs: tuple[str, ...] = DOCS) -> list[Command]:
    """Every command of the pages `docs`, in page order."""
    found: list[Command] = []
    for pattern in docs:
        for path in sorted(glob.glob(str(repo / pattern))):
            found += extract(Path(path), str(Path(path).relative_to(repo)))
    return found


# ----------------------------------------------------------------------------- planning


@dataclass(frozen=True)
class Plan:
    """How one command is run: the text run (None when skipped), the rule and its reason, and
    the shell lines that the page's earlier commands left (`carried`), run before it."""

    command: Command
    run: str | None
    rule: Rule | None
    timeout: float
    carried: tuple[str, ...] = ()

    @property
    def why(self) -> str:
        return self.rule.why if self.rule else "as written"


def rule_for(text: str, rules: tuple[Rule, ...] = RULES) -> Rule | None:
    """The first rule whose pattern matches `text`, or None."""
    return next((r for r in rules if re.search(r.match, text)), None)


#: a shell command that only sets a variable: the reader's shell keeps it for the next commands
_ASSIGNMENT = re.compile(r"""^(export\s+)?[A-Za-z_]\w*=("[^"]*"|'[^']*'|[^\s;&|'"]*)$""")


def plan(
    command: Command,
    repo: Path = REPO,
    rules: tuple[Rule, ...] = RULES,
    carried: tuple[str, ...] = (),
) -> Plan:
    """What running `command` means (module docstring), after the lines `carried`."""
    if command.language == "file":  # a file the page shows: written as it is
        return Plan(command, command.text, None, 0.0)
    rule = rule_for(command.text, rules)
    if rule is not None and rule.skip:
        return Plan(command, None, rule, 0.0, carried)
    text = command.text
    if command.language in SHELL_LANGUAGES:
        for pattern, replacement in EVERYWHERE:
            text = re.sub(pattern, replacement, text)
    if rule is not None:
        for pattern, replacement in rule.replace:
            text = re.sub(pattern, replacement, text)
        text = re.sub(r"  +", " ", text).rstrip() + rule.append
    text = text.replace("{repo}", str(repo))
    return Plan(command, text, rule, rule.timeout if rule else TIMEOUT_S, carried)


def plans(
    commands: list[Command], repo: Path = REPO, rules: tuple[Rule, ...] = RULES
) -> list[Plan]:
    """The plans of `commands`, each after the lines its page's earlier commands carry: a
    variable a command sets (`_ASSIGNMENT`) and its rule's ``carry``."""
    carried: dict[str, tuple[str, ...]] = {}
    found: list[Plan] = []
    for command in commands:
        before = carried.get(command.file, ())
        p = plan(command, repo, rules, before)
        found.append(p)
        if p.run is None or command.language not in SHELL_LANGUAGES:
            continue
        if _ASSIGNMENT.match(command.text):
            before += (p.run,)
        if p.rule is not None and p.rule.carry:
            before += (p.rule.carry.replace("{repo}", str(repo)),)
        carried[command.file] = before
    return found


def install(project: Path, site: Path) -> None:
    """`project` (a folder with a pyproject.toml) installed into `site` as pip installs it, without
    building it: its packages copied, its metadata and entry points in NAME-VERSION.dist-info."""
    config = tomllib.loads((project / "pyproject.toml").read_text())
    meta = config["project"]
    packages = config.get("tool", {}).get("setuptools", {}).get("packages", [])
    info = site / f"{meta['name'].replace('-', '_')}-{meta['version']}.dist-info"
    info.mkdir(parents=True, exist_ok=True)
    for package in packages:
        folder = package.replace(".", "/")
        shutil.copytree(
            project / folder, site / folder, ignore=shutil.ignore_patterns("__pycache__")
        )
    (info / "METADATA").write_text(
        f"Metadata-Version: 2.1\nName: {meta['name']}\nVersion: {meta['version']}\n"
    )
    lines = []
    for group, points in meta.get("entry-points", {}).items():
        lines += [f"[{group}]", *(f"{name} = {value}" for name, value in points.items()), ""]
    (info / "entry_points.txt").write_text("\n".join(lines))
    tops = sorted({package.split(".")[0] for package in packages})
    (info / "top_level.txt").write_text("".join(f"{top}\n" for top in tops))
    (info / "INSTALLER").write_text("check_doc_commands\n")


def deduplicated(planned: list[Plan]) -> list[Plan]:
    """`planned`, a command run as an earlier one was (after the same carried lines) skipped,
    unless it names its page's folder, whose later commands read what it writes there."""
    seen: dict[tuple[str, tuple[str, ...], str], str] = {}
    found: list[Plan] = []
    for p in planned:
        key = (p.command.language, p.carried, p.run or "")
        if p.run is None or p.command.language == "file" or "{here}" in p.run:
            pass
        elif key in seen:
            p = Plan(p.command, None, Rule("", f"the same command ran at {seen[key]}"), 0)
        else:
            seen[key] = p.command.where
        found.append(p)
    return found


# ------------------------------------------------------------------------------ running


class StubEndpoint:
    """An OpenAI-compatible server on 127.0.0.1: GET /v1/models, POST /v1/completions and
    /v1/chat/completions, each answered with three numbers drawn from the request (so that a
    retry at another seed gets another answer)."""

    def __init__(self) -> None:
        class Handler(BaseHTTPRequestHandler):
            def do_GET(self):  # noqa: N802 - http.server's name
                if self.path.rstrip("/").endswith("/models"):
                    self._send({"object": "list", "data": [
                        {"id": "stub", "object": "model", "owned_by": "doc-check"}]})  # fmt: skip
                else:
                    self._send({"error": {"message": "not found"}}, 404)

            def do_POST(self):  # noqa: N802
                request = json.loads(self.rfile.read(int(self.headers.get("Content-Length", 0))))
                digest = hashlib.sha256(json.dumps(request, sort_keys=True).encode()).digest()
                text = " ".join(f"{(b - 128) / 4000:.3f}" for b in digest[:3])
                choice = {"index": 0, "finish_reason": "stop", "logprobs": None}
                if self.path.endswith("/chat/completions"):
                    choice["message"] = {"role": "assistant", "content": text}
                    kind = "chat.completion"
                else:
                    choice["text"] = text
                    kind = "text_completion"
                self._send({"id": "stub", "object": kind, "created": 0,
                            "model": request.get("model"), "choices": [choice]})  # fmt: skip

            def _send(self, body, status=200):
                data = json.dumps(body).encode()
                self.send_response(status)
                self.send_header("Content-Type", "application/json")
                self.send_header("Content-Length", str(len(data)))
                self.end_headers()
                self.wfile.write(data)

            def log_message(self, *args):
                pass

        self.server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.url = f"http://127.0.0.1:{self.server.server_address[1]}/v1"
        threading.Thread(target=self.server.serve_forever, daemon=True).start()

    def close(self) -> None:
        self.server.shutdown()
        self.server.server_close()


def environment(scratch: Path, endpoint: str, repo: Path = REPO) -> dict[str, str]:
    """A headless machine's environment for the commands (module docstring)."""
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "DISPLAY")}
    env["PATH"] = f"{repo / '.venv' / 'bin'}{os.pathsep}{env.get('PATH', '')}"
    env["ICPI_CACHE_DIR"] = str(scratch / "llm-cache")
    env["OPENAI_BASE_URL"] = endpoint
    env["OPENAI_API_KEY"] = "doc-check"
    env.pop("VIRTUAL_ENV", None)
    return env


@dataclass
class Outcome:
    plan: Plan
    ok: bool
    seconds: float
    output: str = ""

    def report(self) -> str:
        c = self.plan.command
        if self.plan.run is None:
            return f"skip {c.where}: {c.text}  ({self.plan.why})"
        if self.ok:
            return f"ok   {c.where} ({self.seconds:.0f} s): {c.text}"
        tail = "\n".join(self.output.splitlines()[-TAIL_LINES:])
        return (
            f"FAIL {c.where}: {c.text}\n     run as: {self.plan.run}  ({self.plan.why})\n"
            f"     after {self.seconds:.0f} s; the end of its output:\n{tail}"
        )


def run(plan_: Plan, cwd: Path, env: dict[str, str], timeout_scale: float = 1.0) -> Outcome:
    """Run one planned command in `cwd`; past its timeout (x `timeout_scale`) it is killed,
    with everything it started."""
    if plan_.run is None:
        return Outcome(plan_, True, 0.0)
    if plan_.command.language == "file":
        target = cwd / str(file_name(plan_.run.splitlines()[0]))
        target.write_text(plan_.run)
        return Outcome(plan_, True, 0.0, f"wrote {target.name}")
    text = plan_.run
    if plan_.command.language in PYTHON_LANGUAGES:
        script = cwd / f"block_{plan_.command.line}.py"
        script.write_text(text.replace("{here}", str(cwd)) + "\n")
        text = f"python {script.name}"
    text = "\n".join((*plan_.carried, text)).replace("{here}", str(cwd))
    argv = ["bash", "-euo", "pipefail", "-c", text]
    timeout = plan_.timeout * timeout_scale
    started = time.perf_counter()
    process = subprocess.Popen(
        argv, cwd=cwd, env=env, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT, text=True, errors="replace", start_new_session=True,
    )  # fmt: skip
    try:
        output, _ = process.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)  # the command and whatever it started
        output, _ = process.communicate()
        message = (
            f"\n(killed after {timeout:.0f} s: a documented command that takes this long "
            "needs a rule with tiny arguments in scripts/check_doc_commands.py, RULES)"
        )
        return Outcome(plan_, False, time.perf_counter() - started, (output or "") + message)
    seconds = time.perf_counter() - started
    output = (output or "") + f"\n(exit status {process.returncode})"
    return Outcome(plan_, process.returncode == 0, seconds, output)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--list", action="store_true", help="print each command and its plan")
    parser.add_argument(
        "--only", default=None, help="run only the commands of files whose path contains this"
    )
    parser.add_argument(
        "--timeout-scale",
        type=float,
        default=float(os.environ.get("ICPI_DOC_TIMEOUT_SCALE", "1")),
        help="multiply every timeout (a machine busy with other jobs; default "
        "$ICPI_DOC_TIMEOUT_SCALE or 1)",
    )
    parser.add_argument(
        "--jobs",
        type=int,
        default=min(2, os.cpu_count() or 1),
        help="pages run at once, each in its own folder (default: 2, or 1 on one core); every "
        "timeout is multiplied by it, since the pages share the cores",
    )
    parser.add_argument(
        "--install",
        nargs=2,
        metavar=("PROJECT", "SITE"),
        help="install PROJECT into the folder SITE (`install`; the rule for `pip install -e`)",
    )
    args = parser.parse_args(argv)
    if args.install:
        install(Path(args.install[0]), Path(args.install[1]))
        return 0
    planned = [p for p in plans(commands_of()) if args.only is None or args.only in p.command.file]
    if args.list:
        for p in planned:
            shown = "skipped" if p.run is None else "\n       ".join((*p.carried, p.run))
            print(f"{p.command.where}: {p.command.text}\n    -> {shown}  ({p.why})")
        return 0
    endpoint = StubEndpoint()
    once = deduplicated(planned)
    jobs = max(1, args.jobs)
    scale = args.timeout_scale * jobs
    started = time.perf_counter()
    try:
        with tempfile.TemporaryDirectory(prefix="icpi-doc-commands-") as scratch:
            scratch = Path(scratch)
            env = environment(scratch, endpoint.url)
            files = list(dict.fromkeys(p.command.file for p in planned))
            page = {f: [p for p in once if p.command.file == f] for f in files}

            def run_page(file: str) -> list[Outcome]:
                cwd = scratch / re.sub(r"\W", "_", file)
                cwd.mkdir()
                return [run(p, cwd, env, scale) for p in page[file]]

            # the longest pages first (most commands that run), each page's lines printed
            # together when it ends
            order = sorted(files, key=lambda f: -sum(p.run is not None for p in page[f]))
            failures = 0
            with ThreadPoolExecutor(max_workers=jobs) as pool:
                for outcomes in pool.map(run_page, order):
                    for outcome in outcomes:
                        print(outcome.report(), flush=True)
                        failures += not outcome.ok
    finally:
        endpoint.close()
    ran = sum(p.run is not None for p in planned)
    print(
        f"{ran - failures} of {ran} commands ran ({len(planned) - ran} skipped, {failures} failed) "
        f"in {time.perf_counter() - started:.0f} s"
    )
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
