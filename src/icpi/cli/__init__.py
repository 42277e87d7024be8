"""The `icpi` command line: tasks, methods, benchmark, report, dataset build/show, render.

    icpi tasks
    icpi methods            # the registered methods; `icpi methods icpi`: its options
    icpi benchmark --preset quickstart
    icpi benchmark --task slide --task slide-gc --instances 10 --iterations 20 \
        --method icpi,knn-5 --model openai:gpt-4o@https://api.openai.com/v1 --out runs/a
    icpi benchmark --out runs/a          # resume an interrupted run with its own settings
    icpi report runs/a
    icpi dataset build --task slide
    icpi render --task slide --instance 0 --theta 0.0,0.3,0.6 --out push.mp4

A thin shell over the package fronts (`icpi.experiments`, `icpi.report`, `icpi.tasks`,
`icpi.data`, `icpi.methods`, `icpi.llm`). Bad input is one message naming the value and what
is accepted, with exit code 1 (2 for malformed options), never a traceback.

    main.py      the application, its command groups, --version, the console script
    options.py   every option, declared once (its help is what --help prints)
    console.py   messages, errors, tables, status lines, a run's stops
    catalog.py   icpi tasks, icpi methods, icpi render
    runs.py      icpi benchmark, icpi improve, icpi repair
    reports.py   icpi report, icpi show, icpi figure qualitative
    datasets.py  icpi dataset build | show | collect
    cache.py     icpi cache info | clear
"""

from icpi.cli.main import app, entry_point, with_optional_values

__all__ = ["app", "entry_point", "with_optional_values"]
