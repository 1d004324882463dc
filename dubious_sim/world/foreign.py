"""Other people's files as scenarios: the DUBIOUS authors' JSON and Moving AI problems.

`convert` turns either into the TOML text of a scenario file (docs/formats.md sections 10, 11);
the text is checked by the TOML reader before it is returned, so what `convert` writes always
validates and gives the same `Scenario` as the source.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dubious_sim.errors import ScenarioError
from dubious_sim.world import authors_json, movingai, scenario_file, toml_text
from dubious_sim.world.scenario import Scenario


@dataclass(frozen=True)
class Converted:
    """A converted file."""

    scenario: Scenario
    """The scenario, as the TOML reader reads `text`."""
    text: str
    """The TOML text of the scenario file."""


def read_text(path: Path, label: str) -> str:
    """A scenario-sized text file (the TOML reader's cap), decoded as UTF-8, read by the
    bounded reader (a FIFO there is refused, not waited on)."""
    try:
        return movingai.read_text_file(path, label, "a file", scenario_file.MAX_FILE_BYTES)
    except ScenarioError as exc:
        if "bytes; at most that many" not in str(exc):
            raise
        raise ScenarioError(f"{label}: more than {scenario_file.MAX_FILE_BYTES} bytes; a "
                            "scenario file may hold at most that many (hard cap)") from None


def problem_reference(text: str) -> tuple[Path, int]:
    """`FILE.GR:K` -> (the file, K >= 1).

    Raises:
        ScenarioError: without a `:K` or with a K that is not a positive integer.
    """
    file, sep, k = text.rpartition(":")
    if not sep or not file or not movingai.plain_integer(k) or int(k) < 1:
        raise ScenarioError(f"--problem {text[:100]!r}: expected FILE.GR:K, K the problem's "
                            f"line counting from 1 after the header (at most "
                            f"{movingai.MAX_DIGITS} digits)")
    return Path(file), int(k)


def grid_problem(map_path: str | Path, problems: str | Path, k: int
                 ) -> tuple[movingai.GridMap, movingai.Problem]:
    """Problem K of a `.GR` file on the given map, checked.

    Raises:
        ScenarioError: a bad map or problem file, K past its last problem, a problem that names
            another map or lies off the map or on a blocked cell.
    """
    listed = movingai.read_problems(problems)
    if k > len(listed):
        raise ScenarioError(f"{problems}: problem {k}: the file holds {len(listed)} problems; "
                            f"expected K in 1..{len(listed)}")
    problem = listed[k - 1]
    grid = movingai.read_map(map_path)
    if problem.map_name != grid.name:
        raise ScenarioError(f"{problems}: line {problem.line}: names the map "
                            f"{problem.map[:60]!r}; expected {grid.name} (the map given)")
    movingai.check_problem(grid, problem, str(problems))
    return grid, problem


def convert(source: str | Path, *, problem: str | None = None) -> Converted:
    """The scenario file of an authors' JSON file, or of a Moving AI map and problem.

    Args:
        source: `exp_*.json`, or a `.map` file.
        problem: for a map, `FILE.GR:K`.

    Raises:
        ScenarioError: one line naming the file, the field or line, and what was expected.
    """
    path = Path(source)
    label = scenario_file.printable_label(str(source))
    suffix = path.suffix.lower()
    if suffix == ".map":
        if problem is None:
            raise ScenarioError(f"{label}: a map needs --problem FILE.GR:K (which problem on "
                                "it to convert)")
        gr, k = problem_reference(problem)
        grid, found = grid_problem(path, gr, k)
        doc = movingai.scenario_document(grid, found, source=gr.name)
        label = f"{gr}:{k}"
    elif suffix == ".json":
        if problem is not None:
            raise ScenarioError(f"{label}: --problem applies to a .map file only")
        doc = authors_json.document(authors_json.parse(read_text(path, label), label),
                                    scenario_file.ScenarioParser(label), stem=path.stem)
    else:
        raise ScenarioError(f"{label}: expected an authors' .json file or a Moving AI .map "
                            "file (with --problem FILE.GR:K)")
    return converted(doc, label)


def converted(doc: dict[str, Any], label: str) -> Converted:
    """Check a scenario document, write its TOML and check the TOML reads back the same."""
    scenario = scenario_file.ScenarioParser(label).scenario(doc)
    text = toml_text.dumps(doc)
    again = scenario_file.loads(text, label=label)
    if again != scenario:
        raise RuntimeError(f"{label}: the TOML written does not read back as the scenario")
    return Converted(scenario=scenario, text=text)
