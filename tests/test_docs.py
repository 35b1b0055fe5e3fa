"""The documentation is the product's front door: it is complete, current and its links work.

The scenario reference is generated from the code and must list every key the loader reads and
nothing it refuses; every option of every script is documented in its guide and every
``--flag`` the docs show exists; every relative link and image resolves; the README and the
guides stay short; no document, package, script or test speaks of issue numbers.
"""

import copy
import re

import pytest

from _infra import ROOT
from test_help import SCRIPTS, _parser_of

pytestmark = pytest.mark.static     # see pytest.ini

DOCS = ROOT / "docs"
GENERATED = {"scenario-reference.md"}
# The guide(s) that document each script's options.
GUIDES = {
    "simulate.py": ["running.md", "video.md"],
    "launch_formation.py": ["running.md", "distributed.md", "network.md"],
    "compare.py": ["studies.md"], "robustness.py": ["studies.md"], "tune.py": ["studies.md"],
    "learning_study.py": ["studies.md"], "validate_gains.py": ["studies.md"],
    "analyze.py": ["bags.md", "video.md"], "replay.py": ["bags.md"], "bag_recover.py": ["bags.md"],
    "bench_inprocess.py": ["speed.md"], "bench_distributed.py": ["speed.md"],
    "bench_faults.py": ["speed.md"], "bench_crash.py": ["speed.md"],
    "bench_studies.py": ["speed.md"],
    "plant_3d_figure.py": ["plant-3d.md"],
    "shm_clean.py": ["development.md"], "fuzz.py": ["development.md"],
    "busy_load.py": ["development.md"], "run_digests.py": ["development.md"],
    "scenario_reference.py": ["development.md"],
}


def _markdown_files():
    return [ROOT / "README.md", ROOT / "CHANGELOG.md"] + sorted(DOCS.rglob("*.md"))


def _guides():
    return [p for p in sorted(DOCS.glob("*.md")) if p.name not in GENERATED]


# --------------------------------------------------------------------------- length, history

def test_readme_is_short_and_starts_with_the_two_commands():
    lines = (ROOT / "README.md").read_text().splitlines()
    assert len(lines) <= 250
    head = "\n".join(lines[:30])
    assert "scripts/setup.sh" in head and "scripts/test.sh" in head


@pytest.mark.parametrize("guide", _guides(), ids=lambda p: p.name)
def test_guides_are_at_most_400_lines(guide):
    assert len(guide.read_text().splitlines()) <= 400


def test_no_internal_references():
    pattern = re.compile(r"\bissues?[ -]?#?\d+", re.I)
    files = [ROOT / "README.md", *DOCS.rglob("*.md")]
    for folder in (ROOT / "ros2_ws" / "src", ROOT / "scripts", ROOT / "tests"):
        files += [p for p in folder.rglob("*") if p.is_file()
                  and p.suffix in (".py", ".md", ".yaml", ".xml", ".cfg", ".sh", ".txt")]
    hits = [f"{p.relative_to(ROOT)}:{i}: {line.strip()}" for p in files
            for i, line in enumerate(p.read_text().splitlines(), 1) if pattern.search(line)]
    assert not hits, "\n".join(hits)


# --------------------------------------------------------------------------- links

def _slug(heading: str) -> str:
    """GitHub's anchor of a heading."""
    text = re.sub(r"[^\w\- ]", "", heading.strip().lower())
    return text.replace(" ", "-")


def _anchors(path) -> set[str]:
    text = re.sub(r"```.*?```", "", path.read_text(), flags=re.S)
    return {_slug(m) for m in re.findall(r"^#+ (.*)$", text, re.M)}


@pytest.mark.parametrize("doc", _markdown_files(), ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_and_images_resolve(doc):
    text = re.sub(r"```.*?```", "", doc.read_text(), flags=re.S)
    broken = []
    for target in re.findall(r"!?\[[^\]]*\]\(([^)\s]+)\)", text):
        if re.match(r"[a-z]+:", target):
            continue                                    # https:, mailto:
        path, _, anchor = target.partition("#")
        file = (doc.parent / path).resolve() if path else doc
        if not file.exists():
            broken.append(target)
        elif anchor and file.suffix == ".md" and anchor not in _anchors(file):
            broken.append(f"{target} (no such heading)")
    assert not broken, f"{doc.relative_to(ROOT)}: {broken}"


# --------------------------------------------------------------------------- script options

def _options(script, monkeypatch) -> set[str]:
    parser = _parser_of(script, monkeypatch)
    return {s for a in parser._actions for s in a.option_strings
            if s.startswith("--") and s != "--help"}


@pytest.mark.parametrize("script", SCRIPTS, ids=[p.name for p in SCRIPTS])
def test_every_option_is_in_its_guide(script, monkeypatch):
    assert script.name in GUIDES, f"{script.name}: name the guide that documents it"
    text = "\n".join((DOCS / g).read_text() for g in GUIDES[script.name])
    assert script.name in text
    missing = [o for o in sorted(_options(script, monkeypatch))
               if not re.search(re.escape(o) + r"(?![\w-])", text)]
    assert not missing, f"{script.name}: options not in {GUIDES[script.name]}: {missing}"


def _commands(text: str) -> list[str]:
    """Code lines (continuations joined) and inline code spans of a Markdown text."""
    out = []
    for block in re.findall(r"```[a-z]*\n(.*?)```", text, flags=re.S):
        out += block.replace("\\\n", " ").splitlines()
    out += re.findall(r"`([^`\n]+)`", re.sub(r"```.*?```", "", text, flags=re.S))
    return out


def test_every_flag_the_docs_show_exists(monkeypatch):
    options = {p.name: _options(p, monkeypatch) for p in SCRIPTS}
    known = set().union(*options.values())
    wrong = []
    for doc in [ROOT / "README.md", *_guides()]:
        for line in _commands(doc.read_text()):
            if re.search(r"\bros2 |--ros-args|rviz2|sysctl|\bpip\b|pytest|test\.sh"
                         r"|\bdask (scheduler|worker)\b|\bssh\b", line):
                continue                                # not our scripts' flags
            named = [n for n in options if re.search(rf"\b{re.escape(n)}\b", line)]
            allowed = options[named[0]] if named else known
            for flag in re.findall(r"(?<![\w-])--[a-z][\w-]*", line):
                if flag not in allowed:
                    wrong.append(f"{doc.name}: {flag} in {line.strip()!r}")
    assert not wrong, "\n".join(wrong)


# --------------------------------------------------------------------------- scenario reference

def _page_keys() -> dict[str, str]:
    text = (DOCS / "scenario-reference.md").read_text()
    return {m.group(1): m.group(2) for m in re.finditer(r"^\| `([^`]+)` \| ([^|]+) \|", text,
                                                        re.M)}


def test_scenario_reference_is_current():
    from iasbrr_bringup.scenario_reference import reference_markdown
    assert (DOCS / "scenario-reference.md").read_text() == reference_markdown(), (
        "regenerate: .venv/bin/python scripts/scenario_reference.py "
        "--out docs/scenario-reference.md")


def _paths(data, prefix=""):
    """Dotted key paths of plain data (list entries as [], offset names as <robot>)."""
    if isinstance(data, dict):
        for key, value in data.items():
            path = f"{prefix}.{key}" if prefix else str(key)
            if prefix == "formation.offsets":
                path = f"{prefix}.<robot>"
            yield path
            yield from _paths(value, path)
    elif isinstance(data, list) and data and all(isinstance(v, dict) for v in data):
        for value in data:
            yield from _paths(value, f"{prefix}[]")


def test_every_key_of_the_shipped_scenarios_is_on_the_page():
    import yaml
    from iasbrr_bringup.scenario import scenario_dir
    keys = _page_keys()
    missing = {p for f in scenario_dir().glob("*.yaml")
               for p in _paths(yaml.safe_load(f.read_text())) if p not in keys}
    assert not missing, sorted(missing)


def _set(data, key: str, value) -> bool:
    """Set a dotted key (``[]``: the first entry, ``<robot>``: the first robot) in ``data``."""
    parts = re.findall(r"[^.\[\]]+|\[\]", key)
    node = data
    for i, part in enumerate(parts[:-1]):
        if part == "[]":
            if not node:
                return False
            node = node[0]
            continue
        if parts[i + 1] == "[]" and part not in node:
            return False
        node = node.setdefault(part, {})
        if not isinstance(node, (dict, list)):
            return False
    last = parts[-1]
    if last == "<robot>":
        last = data["robots"][0]["name"]
    if last in node:
        return True                                     # present already: the parse read it
    node[last] = value
    return True


def _accepted(key: str, value) -> bool:
    from iasbrr_bringup.scenario import ScenarioError, parse_scenario
    from iasbrr_bringup.scenario_reference import covering_scenarios
    for data in covering_scenarios():
        data = copy.deepcopy(data)
        if not _set(data, key, value):
            continue
        try:
            parse_scenario(data)
            return True
        except ScenarioError as exc:
            if "unknown key" not in str(exc):
                return True                             # read, and judged on its value
    return False


def test_the_loader_accepts_every_key_on_the_page_and_refuses_others():
    from iasbrr_bringup.scenario_reference import reference_keys
    refused = []
    for doc in reference_keys():
        if doc.kind in ("mapping", "list") or doc.key.startswith("trajectory."):
            continue                  # sections; the trajectory's keys are its type's fields
        value = doc.default if doc.default not in (..., None) else 1.0
        if not _accepted(doc.key, copy.deepcopy(value)):
            refused.append(doc.key)
    assert not refused, refused
    assert set(_page_keys()) == {d.key for d in reference_keys()}
    assert not _accepted("controller.gains.k9", 1.0)
    assert not _accepted("plant.uncertainty.friction.viscous", 1.0)
