"""``icpi cache info | clear``: the language models' response cache."""

from __future__ import annotations

from icpi.cli.console import (
    print_table,
    say,
    user_errors,
)
from icpi.cli.options import (
    CacheDir,
    ModelReplies,
)


def cache_info_command(cache: CacheDir = None) -> None:
    """Where the response cache is, how big, and how many replies of which model it holds."""
    from icpi.llm import cache_info

    with user_errors():
        info = cache_info(cache)
    if not info.exists:
        say(f"no response cache at {info.path} (it is made on the first cached reply)")
        return
    rows = [("replies", str(info.entries)), ("size", f"{info.size_bytes / 1e6:.2f} MB"),
            ("stored", f"{info.oldest} .. {info.newest}" if info.entries else "-")]  # fmt: skip
    rows += [(f"model {name}", str(count)) for name, count in info.by_model.items()]
    print_table(f"response cache {info.path}", ("", ""), rows, show_header=False)


def cache_clear_command(cache: CacheDir = None, model: ModelReplies = None) -> None:
    """Delete the cached replies (all, or one model's); the next run asks the model again."""
    from icpi.llm import CACHE_FILE, clear_cache, default_cache_dir

    with user_errors():
        removed = clear_cache(cache, model=model)
    where = (cache if cache is not None else default_cache_dir()) / CACHE_FILE
    which = f" of model {model}" if model else ""
    say(f"deleted {removed} cached repl{'y' if removed == 1 else 'ies'}{which} from {where}")
