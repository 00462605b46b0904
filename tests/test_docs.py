"""The documentation: the MkDocs site builds with warnings as errors, every env id has its generated page,
the navigation picks up pages as they come, and the README is a landing page whose links all resolve."""

from __future__ import annotations

import importlib.util
import os
import re
import shutil
import subprocess
import sys
from types import SimpleNamespace

import pytest

from fluidroll_env.envs.registry import ENV_IDS, TASKS

pytest.importorskip("mkdocs")
pytest.importorskip("mkdocstrings")

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DOCS = os.path.join(ROOT, "docs")


def build(config: str, site: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-f", config, "-d", site],
                          capture_output=True, text=True, timeout=600, cwd=ROOT)


def hook():
    spec = importlib.util.spec_from_file_location("docs_site_hook", os.path.join(DOCS, "hooks", "site.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    """The site, built once for the module (``mkdocs build --strict``); the build's result is checked."""
    folder = tmp_path_factory.mktemp("site")
    result = build(os.path.join(ROOT, "mkdocs.yml"), str(folder / "site"))
    return folder, result


def test_site_builds_strictly_with_a_page_per_env_id(site):
    """`mkdocs build --strict` passes, and every registered id has its page: the task's docstring, its
    observation entries, reward terms and animation, captioned with the controller the animation shows."""
    tmp_path, result = site
    assert result.returncode == 0, result.stderr[-3000:]
    import gymnasium as gym

    for env_id, kwargs in ENV_IDS.items():
        page = tmp_path / "site" / "envs" / env_id / "index.html"
        assert page.exists(), f"no page for {env_id}"
        html = page.read_text(encoding="utf-8")
        env = gym.make(env_id)
        for word in (env_id, *env.unwrapped.task.terms, *env.unwrapped.core.observation_names):
            assert f"<code>{word}</code>" in html or f">{word}<" in html, (env_id, word)
        assert TASKS[kwargs["task"]].__doc__.split("\n")[0].split(":")[0] in html
        assert f'src="../../figures/envs/{env_id}.gif"' in html
        shown = TASKS[kwargs["task"]].showcase
        assert f"The <code>{shown}</code> controller on the episode" in html, (env_id, shown)
        env.close()
    index = (tmp_path / "site" / "envs" / "index.html").read_text(encoding="utf-8")
    assert all(f'href="{env_id}/"' in index for env_id in ENV_IDS)
    assert (tmp_path / "site" / "api" / "index.html").read_text(encoding="utf-8").count("doc-heading") > 20


def test_the_site_loads_nothing_from_outside_and_highlights_its_code(site):
    """No page names a script or a stylesheet on another host (no CDN: the site works offline); code blocks are
    highlighted at build time (Pygments' token classes), styled by the site's own stylesheet."""
    tmp_path, result = site
    assert result.returncode == 0, result.stderr[-3000:]
    pages = [os.path.join(folder, name) for folder, _, names in os.walk(tmp_path / "site") for name in names
             if name.endswith(".html")]
    assert len(pages) > 20
    for path in pages:
        html = open(path, encoding="utf-8").read()
        outside = re.findall(r'<(?:script|link)\b[^>]*(?:src|href)="((?:https?:)?//[^"]+)"', html)
        assert outside == [], (path, outside)
    see_it = (tmp_path / "site" / "see-it" / "index.html").read_text(encoding="utf-8")
    assert re.search(r'<div class="codehilite"><pre>.*<span class="kn">from</span>', see_it, re.S)
    assert 'href="../css/extra.css"' in see_it
    css = (tmp_path / "site" / "css" / "extra.css").read_text(encoding="utf-8")
    assert ".codehilite .kn" in css


def test_wide_tables_show_every_column(site):
    """In a browser 1000 px wide, every table of the pages with the widest ones fits its column of the page (its
    cells wrap), so no right-hand column is hidden past the edge; the pages load nothing but their own files."""
    from test_replay import CHROMIUM_FLAGS, chromium_or_skip

    chromium = chromium_or_skip()
    from playwright.sync_api import sync_playwright

    tmp_path, result = site
    assert result.returncode == 0, result.stderr[-3000:]
    requests = []
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium, headless=True, args=CHROMIUM_FLAGS)
        try:
            page = browser.new_page(viewport={"width": 1000, "height": 800})
            page.on("request", lambda r: requests.append(r.url))
            for name in ("see-it", "envs/FluidRollPit-v0"):
                page.goto(f"file://{tmp_path}/site/{name}/index.html")
                page.wait_for_load_state("load")
                widths = page.evaluate("""() => Array.from(document.querySelectorAll('.rst-content table')).map(
                    t => [t.scrollWidth, t.parentElement.clientWidth])""")
                assert widths, name
                for table, room in widths:
                    assert table <= room + 1, (name, table, room)
        finally:
            browser.close()
    assert requests and all(url.startswith("file://") for url in requests), [u for u in requests if "file:" not in u]


def test_broken_internal_links_fail_the_build(tmp_path):
    """A link to a missing page or to a missing heading of a page is an error, not a warning."""
    docs = tmp_path / "docs"
    shutil.copytree(DOCS, docs)
    (docs / "broken.md").write_text("# Broken\n\n[gone](no-such-page.md), [no heading](model.md#no-such-heading)\n")
    config = tmp_path / "mkdocs.yml"
    text = open(os.path.join(ROOT, "mkdocs.yml"), encoding="utf-8").read()
    config.write_text(text.replace("docs_dir: docs", f"docs_dir: {docs}").replace("- docs/hooks/site.py",
                                                                                 f"- {docs}/hooks/site.py"))
    result = build(str(config), str(tmp_path / "site"))
    assert result.returncode != 0
    assert "no-such-page.md" in result.stderr and "no-such-heading" in result.stderr


def test_navigation_lists_the_pages_there_are(tmp_path):
    """Known pages in their order, a colleague's page once it exists, any other page after them; none missing."""
    for name in ("index.md", "model.md", "terrain.md", "zz-notes.md", "training.md"):
        (tmp_path / name).write_text(f"# {name}\n")
    config = SimpleNamespace(docs_dir=str(tmp_path), markdown_extensions=[])
    hook().on_config(config)
    flat = [next(iter(entry.values())) if isinstance(entry, dict) else entry for entry in config.nav]
    assert flat[0] == "index.md" and isinstance(flat[1], list)  # the generated env pages come second
    assert flat[1] == ["envs/index.md", *(f"envs/{env_id}.md" for env_id in ENV_IDS)]
    assert flat[2:] == ["model.md", "training.md", "terrain.md", "zz-notes.md"]  # no benchmark.md: not listed


def test_docstring_tables_and_doctests_become_markdown():
    """reStructuredText simple tables in docstrings become Markdown tables, bare doctests code blocks."""
    lines = ["Text.", "", "=====  =======  ===", "name   unit     x", "=====  =======  ===",
             "``a``  m        1", "``bb`` s        a|b", "=====  =======  ===", "", ">>> 1 + 1", "2", "", "End."]
    out = hook().docstring_markdown(lines)
    assert "| name | unit | x |" in out and "| ``a`` | m | 1 |" in out and "| ``bb`` | s | a\\|b |" in out
    assert out[out.index("```pycon") + 1:out.index("```pycon") + 3] == [">>> 1 + 1", "2"]
    assert out[0] == "Text." and out[-1] == "End."


README = open(os.path.join(ROOT, "README.md"), encoding="utf-8").read()


def test_readme_is_a_landing_page():
    """Under 12,000 characters; it starts with the two commands, then the race GIF, small enough to load."""
    assert len(README) < 12_000
    head = README.split("\n")
    assert head[0] == "# FluidRoll"
    blocks = re.findall(r"<!-- (main|test)-command -->\n```bash\n(.+)\n```", README)
    assert [kind for kind, _ in blocks] == ["main", "test"]
    assert README.index("<!-- main-command -->") < 400  # nothing but the title and one sentence before them
    first_image = re.search(r"!\[[^\]]*\]\(([^)]+)\)", README)
    assert first_image.group(1) == "docs/figures/race.gif"
    assert first_image.start() > README.index("<!-- test-command -->")
    size = os.path.getsize(os.path.join(ROOT, first_image.group(1)))
    assert size < 2_000_000, size


def anchors(markdown: str) -> set[str]:
    """The anchors of a Markdown page's headings (MkDocs' toc slugs)."""
    out = set()
    for heading in re.findall(r"^#+ (.+)$", markdown, re.M):
        slug = re.sub(r"[^\w\s-]", "", heading.lower()).strip()
        out.add(re.sub(r"[\s]+", "-", slug))
    return out


def test_readme_links_resolve():
    """Every relative link and image of the README names a file of the repository (and an existing heading)."""
    links = re.findall(r"\]\(([^)\s]+)\)", README)
    assert len(links) >= 10
    for link in links:
        if re.match(r"[a-z]+:", link):
            continue
        path, _, anchor = link.partition("#")
        target = os.path.join(ROOT, path)
        assert os.path.exists(target), link
        if anchor:
            assert anchor in anchors(open(target, encoding="utf-8").read()), link


# Each section the README once held, by a sentence of it, and the page it now lives on.
MOVED_SECTIONS = [
    ("The model, in one paragraph", "paper.md", "The carrier's rotation θ and the core's angle γ in the pipe obey"),
    ("Errata", "paper.md", "Where this model departs from the paper's text (errata)"),
    ("The environment", "getting-started.md", "`FluidRoll-v0` is the paper's distance task"),
    ("One core, every scale", "getting-started.md", "presents the same batch to\nStable-Baselines3"),
    ("Tasks", "tasks.md", "Domain randomisation works for every task"),
    ("Training", "training.md", "`train.py` is rl-baselines3-zoo's command in small"),
    ("Benchmarking controllers", "evaluation.md", "Every controller runs on the same episodes"),
    ("Shipped agents", "training.md", "`agents/pretrained/` holds trained agents"),
    ("Reproducing the paper", "paper.md", "One command reruns Section V of the paper"),
    ("The paper's claims", "paper.md", "Six of the paper's eight statements hold in this model"),
    ("A design question", "paper.md", "The critical torque grows almost in proportion to the core mass"),
    ("Hyper-parameter sweeps", "sweeps.md", "searches an algorithm's hyper-parameters with"),
    ("PostgreSQL", "sweeps.md", "Set up a PostgreSQL server that every machine can reach"),
    ("Speed", "speed.md", "measures, in one process, the env-steps per second"),
    ("Errors and recovery", "errors.md", "Bad input is refused where it enters"),
    ("Development", "development.md", "The compiled kernels are cached by numba"),
    ("Citing", "index.md", "Please cite that paper when\nyou use the model"),
]


@pytest.mark.parametrize("section, page, sentence", MOVED_SECTIONS, ids=[s for s, _, _ in MOVED_SECTIONS])
def test_the_readmes_former_sections_live_in_the_docs(section, page, sentence):
    text = open(os.path.join(DOCS, page), encoding="utf-8").read()
    assert sentence in text, f"{section!r} is no longer on docs/{page}"


def test_media_script_draws_the_picture(tmp_path):
    """docs/make_media.py draws the robot's picture (the other jobs share its code with evaluate.py --video)."""
    result = subprocess.run([sys.executable, os.path.join(DOCS, "make_media.py"), "picture", "--out", str(tmp_path)],
                            capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert result.returncode == 0, result.stderr
    from PIL import Image

    assert Image.open(tmp_path / "fluidroll.png").size == (600, 400)
    bad = subprocess.run([sys.executable, os.path.join(DOCS, "make_media.py"), "nope"], capture_output=True,
                         text=True, timeout=300, cwd=ROOT)
    assert bad.returncode == 2 and "unknown nope" in bad.stderr


def test_model_and_terrain_figures_are_what_the_code_measures():
    """docs/model.md §11's climb at 6° and docs/terrain.md's normal force at 1 mN·m are what the env gives: the
    PD law from rest climbs X(4 s) on a 6° slope, and a constant 1 mN·m from rest takes N to its minimum."""
    import math

    import gymnasium as gym

    from fluidroll_env.control import make_controller
    from fluidroll_env.control.rollout import run_episode
    from fluidroll_env.physics.terrain import Terrain

    model = open(os.path.join(DOCS, "model.md"), encoding="utf-8").read()
    terrain = open(os.path.join(DOCS, "terrain.md"), encoding="utf-8").read()
    climb = float(re.search(r"climbs (\d+\.\d+) m in 4 s at 6°", model).group(1))
    step_ends, within = (float(v.replace("−", "-")) for v in re.search(
        r"at 1 mN·m (−\d+\.\d) N at the step\s+ends \((−\d+\.\d) N within the steps", terrain).groups())

    env = gym.make("FluidRoll-v0", terrain=Terrain.slope(math.radians(6)), reset_noise_scale=0.0)
    x = run_episode(env, make_controller("pd"), seed=0)["horizontal_position"]
    env.close()
    assert len(x) == 201 and climb == pytest.approx(x[-1], abs=0.005)
    for dt, figure in ((0.02, step_ends), (0.001, within)):
        env = gym.make("FluidRoll-v0", max_torque=1e-3, reset_noise_scale=0.0, dt=dt,
                       max_episode_steps=round(4 / dt))
        force = run_episode(env, make_controller("const:1"), seed=0)["normal_force"]
        env.close()
        assert len(force) == round(4 / dt) + 1 and figure == pytest.approx(force.min(), abs=0.05)
