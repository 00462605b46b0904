"""MkDocs hooks of the FluidRoll site: the navigation, and one page per env id generated from the registry.

``mkdocs.yml`` names this file under ``hooks``. The navigation lists the pages of `NAV` that
exist, in that order, then every other page of ``docs/`` (so a page added later appears
without touching the configuration, and a page not there yet breaks nothing). The pages
``envs/index.md`` and ``envs/<id>.md`` are generated from ``fluidroll_env.envs.registry``
(`ENV_IDS`, `TASKS`) at every build: the id's task docstring, its spaces, reward terms,
metrics, options and episode length, the animation ``figures/envs/<id>.gif`` (drawn by
``python docs/make_media.py envs``) and the environment class's docstring. `DocstringMarkdown`
lets pages and docstrings (rendered by mkdocstrings) use two forms of the package's docstrings
that Markdown lacks: reStructuredText simple tables (``====  ====`` borders) and bare doctest
lines (``>>> ...``), which it turns into Markdown tables and code blocks.
"""

from __future__ import annotations

import inspect
import os
import re

ENV_SECTION = "Environments"
NAV = [
    ("Home", "index.md"),
    ("Getting started", "getting-started.md"),
    (ENV_SECTION, None),
    ("Tasks and randomisation", "tasks.md"),
    ("Seeing it move: videos, replay, play", "see-it.md"),
    ("The model", "model.md"),
    ("Reproducing the paper", "paper.md"),
    ("Evaluating controllers", "evaluation.md"),
    ("Benchmark", "benchmark.md"),
    ("Training and shipped agents", "training.md"),
    ("Hyper-parameter sweeps", "sweeps.md"),
    ("Identification", "identify.md"),
    ("Terrain", "terrain.md"),
    ("Prototype", "prototype.md"),
    ("From policy to robot: export, HIL", "export.md"),
    ("Speed", "speed.md"),
    ("Errors and recovery", "errors.md"),
    ("Development", "development.md"),
    ("Python API", "api.md"),
]
"""The site's pages in navigation order (a missing one is left out); None marks the generated env pages."""


def env_ids() -> list[str]:
    from fluidroll_env.envs.registry import ENV_IDS

    return list(ENV_IDS)


def on_config(config):
    config.markdown_extensions.append(DocstringMarkdown())
    docs = config.docs_dir
    known = {path for _, path in NAV if path}
    nav = []
    for title, path in NAV:
        if path is None:
            nav.append({title: ["envs/index.md", *(f"envs/{env_id}.md" for env_id in env_ids())]})
        elif os.path.exists(os.path.join(docs, path)):
            nav.append({title: path})
    others = []
    for folder, _, names in os.walk(docs):
        for name in names:
            rel = os.path.relpath(os.path.join(folder, name), docs).replace(os.sep, "/")
            if name.endswith(".md") and rel not in known and not rel.startswith(("hooks/", "envs/")):
                others.append(rel)
    nav += sorted(others)
    config.nav = nav
    return config


def on_files(files, config):
    from mkdocs.structure.files import File

    for path, text in env_pages(config.docs_dir).items():
        files.append(File.generated(config, path, content=text))
    return files


# -- reStructuredText tables and doctests in docstrings ------------------------------------------

BORDER = re.compile(r"^(\s*)(=+)( +=+)*\s*$")


def _table(lines: list[str]) -> list[str]:
    """A reStructuredText simple table (borders of ``=`` runs, an optional header) as a Markdown table."""
    border = lines[0]
    indent = len(border) - len(border.lstrip())
    spans = [m.span() for m in re.finditer(r"=+", border)]

    def cells(line: str) -> list[str]:
        starts, out = [a for a, _ in spans] + [max(len(line), spans[-1][0])], []
        for k in range(1, len(starts) - 1):  # a cell that overruns its column pushes the next one right
            starts[k] = max(starts[k], starts[k - 1])
            while 0 < starts[k] < len(line) and line[starts[k] - 1] != " " and line[starts[k]] != " ":
                starts[k] += 1
        for a, b in zip(starts, starts[1:]):
            out.append(line[a:b].strip().replace("|", "\\|"))
        return out

    body = [line for line in lines[1:] if not BORDER.match(line)]
    borders = [i for i, line in enumerate(lines) if BORDER.match(line)]
    has_header = len(borders) >= 3
    header = cells(body[0]) if has_header else [""] * len(spans)
    rows = [cells(line) for line in (body[1:] if has_header else body) if line.strip()]
    pad = " " * indent
    out = [pad + "| " + " | ".join(header) + " |", pad + "|" + "|".join(" --- " for _ in spans) + "|"]
    return out + [pad + "| " + " | ".join(row) + " |" for row in rows]


def docstring_markdown(lines: list[str]) -> list[str]:
    """``lines`` with reStructuredText simple tables as Markdown tables and bare doctests fenced as code."""
    out, i, fenced = [], 0, False
    while i < len(lines):
        line = lines[i]
        if line.lstrip().startswith(("```", "~~~")):
            fenced = not fenced
        if not fenced and BORDER.match(line) and line.strip():
            end = i + 1
            borders = 1
            while end < len(lines) and lines[end].strip() and borders < 3:
                borders += bool(BORDER.match(lines[end]))
                end += 1
                if borders == 2 and (end >= len(lines) or not lines[end].strip()):
                    break  # a table without a header ends at its second border
            if borders >= 2:
                out += ["", *_table(lines[i:end]), ""]
                i = end
                continue
        if not fenced and line.lstrip().startswith(">>> "):
            indent = line[: len(line) - len(line.lstrip())]
            end = i
            while end < len(lines) and lines[end].strip():
                end += 1
            out += ["", indent + "```pycon", *lines[i:end], indent + "```", ""]
            i = end
            continue
        out.append(line)
        i += 1
    return out


try:
    from markdown.extensions import Extension
    from markdown.preprocessors import Preprocessor

    class _DocstringPreprocessor(Preprocessor):
        def run(self, lines):
            return docstring_markdown(lines)

    class DocstringMarkdown(Extension):
        """The Markdown extension that applies `docstring_markdown` before code blocks are read."""

        def extendMarkdown(self, md):  # noqa: N802 (the Markdown API's name)
            md.preprocessors.register(_DocstringPreprocessor(md), "fluidroll_docstrings", 27)
except ImportError:  # the hook is imported only by MkDocs, which brings Markdown
    pass


# -- the env pages ---------------------------------------------------------------------------------


def demoted(markdown: str, levels: int = 1) -> str:
    """``markdown`` with every heading ``levels`` deeper (``## A`` → ``### A``), code blocks left alone."""
    out, fenced = [], False
    for line in markdown.splitlines():
        if line.lstrip().startswith("```"):
            fenced = not fenced
        out.append("#" * levels + line if not fenced and re.match(r"#+ ", line) else line)
    return "\n".join(out)


def first_sentence(text: str) -> str:
    return re.split(r"(?<=[.:])\s", " ".join(text.split("\n\n")[0].split()), maxsplit=1)[0]


def _number(v: float) -> str:
    return f"{v:g}" if abs(v) < 1e6 else "∞"


def env_pages(docs_dir: str) -> dict[str, str]:
    """``{"envs/index.md": ..., "envs/<id>.md": ...}``: the generated pages."""
    import gymnasium as gym

    import fluidroll_env  # registers the ids
    from fluidroll_env.envs.registry import ENV_IDS, TASKS
    from fluidroll_env.envs.tasks import COMMON_METRICS

    pages = {}
    rows = []
    for env_id, kwargs in ENV_IDS.items():
        spec = gym.spec(env_id)
        env = gym.make(env_id)
        base = env.unwrapped
        task = base.task
        task_cls = TASKS[kwargs["task"]]
        core = base.core
        doc = inspect.getdoc(task_cls) or ""
        steps = spec.max_episode_steps
        seconds = steps * base.dt
        options = {k: v for k, v in kwargs.items() if k != "task"}
        gains = ", ".join(f"`{k}={v}`" for k, v in task.baseline_gains.items())
        gif = f"figures/envs/{env_id}.gif"
        if os.path.exists(os.path.join(docs_dir, gif)):
            shown = task_cls.showcase  # the controller docs/make_media.py draws for this task
            picture = (f"![{env_id}: the {shown} controller on episode env.reset(seed=0)](../{gif})\n\n"
                       f"*The `{shown}` controller on the episode `env.reset(seed=0)`, drawn by the environment's "
                       f"renderer (`python docs/make_media.py envs`).*")
        else:
            picture = f"*No animation of {env_id} yet: `python docs/make_media.py envs` draws it.*"
        lines = [
            f"# {env_id}",
            "",
            picture,
            "",
            first_sentence(doc),
            "",
            "| | |",
            "| --- | --- |",
            f"| make | `gym.make(\"{env_id}\")` |",
            f"| vector | `gym.make_vec(\"{env_id}\", num_envs=N, vectorization_mode=\"vector_entry_point\")` |",
            f"| task | `{task.name}` (`{task_cls.__module__}.{task_cls.__name__}`) |",
            f"| options | {', '.join(f'`{k}={v!r}`' for k, v in options.items()) or '–'} |",
            f"| action space | `{env.action_space}` |",
            f"| observation space | `Box({core.observation_low.size},)` of float32 (entries below) |",
            f"| episode | {steps} steps of {base.dt * 1e3:g} ms ({seconds:g} s), then truncated |",
            f"| reward terms | {', '.join(f'`{t}`' for t in task.terms)} |",
            f"| classical baseline | `pd`, outer-loop gains {gains} |",
            "",
            "## The task",
            "",
            demoted(doc, 2),
            "",
            "## Observation",
            "",
            "| index | entry | low | high |",
            "| ---: | --- | ---: | ---: |",
        ]
        for i, (name, low, high) in enumerate(zip(core.observation_names, core.observation_low,
                                                  core.observation_high)):
            lines.append(f"| {i} | `{name}` | {_number(float(low))} | {_number(float(high))} |")
        lines += ["", "## Reward terms", "",
                  "Each step's reward is the sum of these terms, and each is reported in "
                  "`info[\"reward_terms\"]` (their definitions are in the task above):", ""]
        lines += [f"* `{t}`" for t in task.terms]
        lines += ["", "## Metrics", "",
                  f"What `evaluate.py --env {env_id}` reports per episode "
                  "([Evaluating controllers](../evaluation.md)):", "",
                  "| key | label | unit | description |", "| --- | --- | --- | --- |"]
        for m in COMMON_METRICS + tuple(task.metrics):
            label, description = (text.replace("|", "\\|") for text in (m.label, m.description))
            lines.append(f"| `{m.key}` | {label} | {m.unit or '–'} | {description} |")
        if core.randomize:
            lines += ["", "## Randomised physics", "",
                      "At every reset each of these parameters is drawn uniformly from its range (from the "
                      "env's `np_random`); the drawn values are in `info[\"randomized\"]`.", "",
                      "| parameter | low | high |", "| --- | ---: | ---: |"]
            lines += [f"| `{name}` | {low:.6g} | {high:.6g} |" for name, low, high in core.randomize]
        lines += ["", "## The environment class", "",
                  f"`{env_id}` is `fluidroll_env.FluidRollEnv` (single) and `fluidroll_env.FluidRollVectorEnv` "
                  "(vector) with the options above. The class's own documentation, for the distance task:", "",
                  demoted(inspect.getdoc(fluidroll_env.FluidRollEnv) or "", 2), ""]
        env.close()
        pages[f"envs/{env_id}.md"] = "\n".join(lines)
        rows.append(f"| [{env_id}]({env_id}.md) | `{task.name}` | {seconds:g} s | {core.observation_low.size} | "
                    f"{', '.join(f'`{t}`' for t in task.terms)} | {first_sentence(doc)} |")
    pages["envs/index.md"] = "\n".join([
        "# Environments", "",
        "Every registered id, generated from `fluidroll_env.envs.registry` (`ENV_IDS`, `TASKS`). Each is a "
        "single env (`gym.make`), a native vector env (`gym.make_vec(..., vectorization_mode="
        "\"vector_entry_point\")`) and, through `fluidroll_env.envs.sb3.make_sb3_env`, a Stable-Baselines3 "
        "`VecEnv`. See also [Tasks and randomisation](../tasks.md).", "",
        "| id | task | episode | observation size | reward terms | what it asks |",
        "| --- | --- | --- | ---: | --- | --- |", *rows, ""])
    return pages
