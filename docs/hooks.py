"""MkDocs hook: replace layout markers in the pages by tables generated from the code.

A line that is exactly ``<!-- layout: KIND -->`` or ``<!-- layout: KIND ENV_ID -->``
is replaced by ``multirotor_gym.envs.layout.markdown(KIND, ENV_ID)``: the Markdown
table of the declared layout (KIND one of "observation", "reward", "info",
"parameters"; with an env id, the observation table includes that id's task block).
The tables are therefore never written by hand and cannot drift from the code.
"""

from __future__ import annotations

import importlib
import re

from mkdocs.exceptions import PluginError

MARKER = re.compile(r"^<!--\s*layout:\s*(?P<kind>[A-Za-z_]+)(?:\s+(?P<env_id>\S+))?\s*-->\s*$", re.MULTILINE)
KINDS = ("observation", "reward", "info", "parameters")


def _layout_markdown():
    """``multirotor_gym.envs.layout.markdown``, or a PluginError that says what is missing."""
    try:
        module = importlib.import_module("multirotor_gym.envs.layout")
    except ModuleNotFoundError as exc:
        if exc.name not in ("multirotor_gym.envs.layout", "multirotor_gym", "multirotor_gym.envs"):
            raise
        raise PluginError(
            "docs/hooks.py: multirotor_gym.envs.layout is missing (it is where the declared observation, "
            "reward, info and parameter layouts live; the <!-- layout: ... --> markers are generated from "
            "its markdown(kind, env_id) function): install the package (pip install -e '.[docs]') at a "
            "commit that has it"
        ) from None
    fn = getattr(module, "markdown", None)
    if not callable(fn):
        raise PluginError("docs/hooks.py: multirotor_gym.envs.layout has no function markdown(kind, env_id=None)")
    return fn


def on_page_markdown(markdown: str, page, config, files) -> str:
    if not MARKER.search(markdown):
        return markdown
    render = _layout_markdown()

    def replace(match: re.Match) -> str:
        kind, env_id = match.group("kind"), match.group("env_id")
        if kind not in KINDS:
            raise PluginError(
                f"{page.file.src_path}: unknown layout kind {kind!r} in {match.group(0).strip()!r}; "
                f"valid kinds: {list(KINDS)}"
            )
        try:
            table = render(kind, env_id) if env_id else render(kind)
        except (TypeError, ValueError, KeyError) as exc:
            raise PluginError(f"{page.file.src_path}: {match.group(0).strip()}: {exc}") from exc
        return table.rstrip("\n")

    return MARKER.sub(replace, markdown)
