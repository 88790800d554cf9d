"""The leaderboard table and `workbench compare`: columns, sorting, cache, resume, failing plug-ins."""

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from workbench.comparison import compare, slug
from workbench.leaderboard import COLUMNS, leaderboard_frame, to_markdown
from workbench.models.systems import get_system
from workbench.records import BoardRecord
from workbench.registry import label

PLUGINS = """
import numpy as np

class Zero:
    def reset(self):
        pass
    def get_control_output(self, x, t):
        return np.zeros(2)

class Pump:
    def reset(self):
        pass
    def get_control_output(self, x, t):
        return np.array([np.clip(3.0 * x[2], -6, 6), 0.0])

class Broken:
    def __init__(self):
        raise RuntimeError("no license for this controller")

class Interrupt:
    def reset(self):
        pass
    def get_control_output(self, x, t):
        raise KeyboardInterrupt
"""


#: Sub-scores that are success fractions of the official grid's units (210 model runs, 21 points of each of the next
#: four tests); the perturbation test's (of 50 profiles) is each record's own.
SUB_SCORES = {"model": 105 / 210, "measurement_noise": 5 / 21, "torque_noise": 1.0, "responsiveness": 1.0,
              "delay": 10 / 21}  # fmt: skip


def scores(perturbation, **others):
    """One seed's sub-scores and their mean, the overall robustness."""
    rob = SUB_SCORES | others | {"perturbation": perturbation}
    return rob | {"overall": sum(rob.values()) / len(rob)}


def record(name, score, perturbation, status="ok", seeds=(0,)):
    """A computed record in its JSON form (`BoardRecord.to_json`); ``perturbation`` (k / 50) is one value (every
    seed) or one per seed."""
    values = perturbation if isinstance(perturbation, (list, tuple)) else [perturbation] * len(seeds)
    return {"controller": name, "system": "pendubot", "status": status, "protocol": "ai-olympics-v2",
            "bound": 6.0, "key": "k" * 64,
            "provenance": {"versions": {"numpy": "x"}, "git_commit": "abc", "platform": "cpu"},
            "performance": {"success": 1, "swingup_time": 1.0, "energy": 8.0, "torque_cost": 2.0,
                            "torque_smoothness": 0.01, "velocity_cost": 60.0, "score": score},
            "seeds": list(seeds),
            "robustness_seeds": {str(s): scores(v) for s, v in zip(seeds, values, strict=True)},
            }  # fmt: skip


def board(records):
    """The v2 board of records in their JSON form."""
    return leaderboard_frame([BoardRecord.from_json(r) for r in records])


def test_a_record_round_trips_through_its_json_form_and_checks_its_source():
    data = record("a", 0.5, [0.6, 0.8], seeds=(0, 1)) | {"combined": {"seed": 0, "runs": 200, "success_fraction": 0.5}}
    typed = BoardRecord.from_json(data)
    assert typed.bound == 6.0 and typed.seeds == (0, 1)
    old = {k: v for k, v in data.items() if k != "bound"} | {"plant_torque": 6.0}  # a records.json of before
    assert BoardRecord.from_json(old) == typed
    assert set(typed.figures) == {"performance", "combined"} and typed.source == "workbench"
    assert BoardRecord.from_json(typed.to_json()) == typed
    assert typed.to_json() == data | {"source": "workbench"}  # the layout of records.json, the source named
    with pytest.raises(ValueError, match="source is one of"):
        BoardRecord(controller="x", system="acrobot", protocol="ai-olympics-v2", source="mine")
    with pytest.raises(ValueError, match="own fields"):
        BoardRecord(controller="x", system="acrobot", protocol="ai-olympics-v2", figures={"seeds": [0]})


def test_table_columns_sorting_and_formatting():
    combined = {"seed": 0, "runs": 200, "success_fraction": 0.055}
    frame = board([record("b", 0.6, 0.0), record("a", 0.5, 1.0) | {"combined": combined},
                   {**record("c", 0.9, 0.9), "status": "failed", "error": "boom"}])  # fmt: skip
    assert list(frame.columns) == COLUMNS
    final_a = (0.5 + scores(1.0)["overall"]) / 2  # 0.684 > b's (0.6 + 0.702) / 2 = 0.651
    assert list(frame["Controller"]) == ["a", "b", "c"]  # final 0.684 > 0.651 > failed
    assert frame["Final Score"][0] == pytest.approx(final_a)
    assert frame["Final Score low"][0] < final_a < frame["Final Score high"][0]
    assert math.isnan(frame["Final Score"][2]) and frame["Status"][2] == "failed: boom"
    assert math.isnan(frame["Final Score low"][2]) and frame["Next Test"][1] == ""  # b: the last computed row
    assert frame["Model [%]"][0] == pytest.approx(50.0)
    assert frame["Combined [%]"][0] == pytest.approx(5.5) and math.isnan(frame["Combined [%]"][1])  # b: none
    md = to_markdown(frame)
    header = [c.strip() for c in md.splitlines()[0].strip("|").split("|")]
    assert header[:2] == ["Rank", "Controller"] and "Final Score" in header and "Git Commit" not in header
    assert "Next p" in header and "Next Test" not in header  # one kind of test: named in the note
    assert f"| {final_a:.3f} [" in md and "failed: boom" in md and "| 5.5 " in md
    assert "nan" not in md.lower()  # a missing figure (b's combined test, c's scores) shows as "-"
    assert "unpaired bootstrap from the sub-scores' counts" in md


def test_a_figure_without_width_is_marked_and_a_deterministic_one_has_its_interval():
    """A test whose every unit succeeded (or none did) has a bootstrap interval of no width: shown alone, marked
    and explained in leaderboard.md; a test the same on every seed but neither 0 nor 1 (the model test's 50 %)
    has the interval its 210 runs allow, not ``± 0.0``; the terminal shows the interval below the figure."""
    from rich.console import Console

    from workbench.leaderboard import NO_WIDTH_MARK, terminal_board

    ours = record("a", 0.5, [0.6, 0.8, 0.7], seeds=(0, 1, 2))
    ours["robustness_seeds"]["1"] = scores(0.8, measurement_noise=7 / 21)
    frame = board([ours])
    row = frame.iloc[0]
    assert row["Model [%]"] == pytest.approx(50.0) and row["Model [%] low"] < 45 and row["Model [%] high"] > 55
    assert row["Torque Noise [%] low"] == row["Torque Noise [%] high"] == 100.0  # the CSV keeps the zero width
    md = to_markdown(frame)
    assert "± " not in md and "[100.0, 100.0]" not in md
    assert f"| 100.0{NO_WIDTH_MARK} " in md and f"{NO_WIDTH_MARK} Every unit of the test succeeded" in md
    assert "| 50.0 [" in md and "| 27.0 [" in md  # model, velocity noise: (5 + 7 + 5) / 63
    console = Console(width=200, record=True)
    console.print(terminal_board(board([record("c", 0.5, 0.7, seeds=(0, 1))])))
    text = console.export_text()
    assert re.search(r"0\.576\s.*\n.*0\.5\d\d–0\.[56]\d\d", text) and "±" not in text  # final, its interval below


@pytest.fixture()
def plugins(tmp_path):
    path = tmp_path / "plugins.py"
    path.write_text(PLUGINS)
    return path


def test_cache_hit_miss_failures_and_determinism(tmp_path, plugins):
    specs = [f"{plugins}:Zero", f"{plugins}:Pump", f"{plugins}:Broken"]
    names = [label(s) for s in specs]  # a plug-in file's row is file.py:attr, whatever the path it was typed with
    out = tmp_path / "reports"
    first = compare(get_system("pendubot"), specs, out=out, robustness=False, animations=False)
    assert set(first.computed) == set(names) and not first.reused
    csv1 = first.leaderboard_csv.read_text()
    assert "no license for this controller" in csv1
    folder = out / "pendubot" / slug(names[0])
    assert (folder / "trajectory.csv.gz").is_file() and (folder / "timeseries.png").is_file()
    assert (folder / "timeseries.png").stat().st_mode & 0o044  # readable by others
    second = compare(get_system("pendubot"), specs, out=out, robustness=False, animations=False)
    assert set(second.reused) == {names[0], names[1]}  # cached; the failing one is retried
    assert second.computed == (names[2],)
    assert second.leaderboard_csv.read_text() == csv1  # same seed: the same table, bit for bit
    forced = compare(get_system("pendubot"), specs[:1], out=out, robustness=False, force=True, animations=False)
    assert forced.computed == (names[0],)
    # a change of the plug-in's file changes its key
    plugins.write_text(PLUGINS + "\n# edited\n")
    assert compare(get_system("pendubot"), specs[:1], out=out, robustness=False, animations=False).computed == (
        names[0],
    )
    assert (out / "README.md").is_file()


def test_a_performance_only_board_has_no_published_rows_and_a_bad_policy_file_is_a_row(tmp_path, plugins):
    """Published rows rank by their final score: beside a board without robustness they would lead it. A
    policy file that cannot be read fails its own row, not the compare."""
    bad = tmp_path / "broken.npz"
    bad.write_bytes(b"not a policy")
    board = compare(
        get_system("pendubot"), [f"{plugins}:Pump", str(bad)], out=tmp_path, robustness=False, animations=False
    )
    frame = board.to_frame()
    assert list(frame["Source"]) == ["reference", "workbench", "workbench"]  # the score's limit, no published row
    row = frame.set_index("Controller").loc[str(bad)]
    assert row["Status"].startswith("failed:") and "broken.npz" in row["Status"]


def test_resume_after_an_interruption(tmp_path, plugins):
    out = tmp_path / "reports"
    with pytest.raises(KeyboardInterrupt):
        compare(
            get_system("pendubot"),
            [f"{plugins}:Zero", f"{plugins}:Interrupt"],
            out=out,
            robustness=False,
            animations=False,
        )
    resumed = compare(
        get_system("pendubot"), [f"{plugins}:Zero", f"{plugins}:Pump"], out=out, robustness=False, animations=False
    )
    assert resumed.reused == ("plugins.py:Zero",) and resumed.computed == ("plugins.py:Pump",)


def test_robustness_columns_are_filled(tmp_path, plugins):
    result = compare(get_system("pendubot"), [f"{plugins}:Zero"], out=tmp_path, robustness=True)
    row = result.records[0]
    assert row.robustness_seeds["0"]["overall"] == 0.0 and row.status == "ok" and row.seeds == (0,)
    folder = tmp_path / "pendubot" / "plugins.py_Zero"
    assert (folder / "robustness.png").is_file() and (folder / "swingup.gif").read_bytes()[:3] == b"GIF"


def test_records_list_their_dependencies_and_only_those_invalidate_them(tmp_path, monkeypatch):
    from workbench import record_cache as cmp

    out = tmp_path / "reports"
    first = compare(get_system("pendubot"), ["ref-ilqr-riccati"], out=out, robustness=False, animations=False)
    deps = first.records[0].dependencies
    assert "controllers/official.py" in deps and "workbench/simulator.py" in deps  # loaded modules
    assert "controllers/data/reference/pendubot_ilqr_trajectory.csv.gz" in deps  # opened data
    assert not any(d.startswith(("reports/", ".cache/")) for d in deps)
    assert "benchmarks/evolsac_speed.py" not in deps  # never imported
    assert compare(get_system("pendubot"), ["ref-ilqr-riccati"], out=out, robustness=False, animations=False).reused
    # a changed dependency (seen through a stand-in project root) invalidates the record
    fake = tmp_path / "root"
    for rel in deps:
        (fake / rel).parent.mkdir(parents=True, exist_ok=True)
        (fake / rel).write_bytes((cmp.ROOT / rel).read_bytes())
    assert cmp.unchanged(deps, fake)
    (fake / "controllers" / "official.py").write_text("# edited\n")
    assert not cmp.unchanged(deps, fake)
    assert not cmp.unchanged({})  # a record without its list is stale


def test_a_record_depends_on_its_own_entry_s_import_closure_only(tmp_path):
    """An edit to one controller module makes stale only the entries that import it: the closure follows
    imports at any depth (lazy ones in functions too), ``"module:attr"`` references and a package's lazy
    re-exports, and never enters the modules that only hand arguments on (the registrations among them: an
    entry's own registration is in its key)."""
    from workbench.record_cache import ROOT, controller_key, import_closure
    from workbench.registry import source_modules

    def closure(*roots):
        return {p.relative_to(ROOT).as_posix() for p in import_closure(roots) if p.is_relative_to(ROOT)}

    lqr = closure(*source_modules("lqr", get_system("pendubot")))
    assert {"controllers/factories.py", "controllers/lqr.py", "models/double_pendulum/parameters.py"} <= lqr
    assert "controllers/robust.py" not in lqr and "controllers/delay_identification.py" not in lqr
    assert "controllers/delay_identification.py" in closure(
        *source_modules("tvlqr-robust-adaptive", get_system("acrobot"))
    )
    grid = closure("workbench.suites.v2.grid", "workbench.registry")
    assert "workbench/simulator.py" in grid
    assert not grid & {"workbench/comparison.py", "workbench/builtin_controllers.py", "workbench/cli/evaluate.py"}
    # the registry's policy loaders are not every record's dependency: a policy file's own start names its loader
    assert not grid & {"controllers/sac.py", "controllers/cartpole_policy.py"}
    assert "controllers/sac.py" in closure(*source_modules("policy.zip", get_system("acrobot")))
    assert "controllers/cartpole_policy.py" in closure(*source_modules("policy.npz", get_system("cartpole")))
    plugin = tmp_path / "mine.py"
    plugin.write_text("from workbench import BatchControllerBase\n\ndef f():\n"
                      "    import workbench.controllers.tvlqr\n\n"
                      "LATER = 'workbench.controllers.mpc:ILQRMPC'\n")  # fmt: skip
    assert {"controllers/base.py", "controllers/tvlqr.py", "controllers/mpc.py"} <= closure(plugin)  # lazy, str
    keys = {controller_key(n, system=get_system("acrobot"), seed=None, bound=6.0, robustness=False, protocol="v")
            for n in ("tvlqr", "ilqr-riccati")}  # fmt: skip
    assert len(keys) == 2


def test_seeds_are_cached_one_by_one_and_ranked_with_intervals(tmp_path):
    """Adding a seed computes only that seed; the leaderboard shows means and 95 % intervals over the seeds,
    and the published rows beside ours."""
    import workbench as wb
    from workbench.comparison import load_robustness_runs
    from workbench.suites.v2.combined import run_combined
    from workbench.suites.v2.suite import COMBINED_SEED

    first = compare(get_system("pendubot"), ["tvlqr"], out=tmp_path, seeds=(0, 1), animations=False)
    assert first.computed == ("tvlqr",)
    folder = tmp_path / "pendubot" / "tvlqr"
    assert set(load_robustness_runs(folder, (0, 1, 2))) == {0, 1} and (folder / "robustness.png").is_file()
    cache = tmp_path / "pendubot" / "cache"
    stamps = {p: p.stat().st_mtime_ns for p in cache.rglob("*.json")}
    again = compare(get_system("pendubot"), ["tvlqr"], out=tmp_path, seeds=(0, 1), animations=False)
    assert again.reused == ("tvlqr",) and {p: p.stat().st_mtime_ns for p in cache.rglob("*.json")} == stamps
    more = compare(get_system("pendubot"), ["tvlqr"], out=tmp_path, seeds=(0, 1, 2), animations=False)
    assert more.computed == ("tvlqr",)
    changed = {p for p in cache.rglob("*.json") if stamps.get(p) != p.stat().st_mtime_ns}
    assert changed == {cache / "tvlqr" / "seed-2.json"}  # neither the performance run nor seeds 0 and 1
    # the combined test: once per controller, cached on its own; a cache from before it computes only it
    expected = run_combined(wb.make("tvlqr", "pendubot"), get_system("pendubot"), seed=COMBINED_SEED).success_fraction
    assert more.records[0].figures["combined"] == {"seed": COMBINED_SEED, "runs": 200, "success_fraction": expected}
    (cache / "tvlqr" / "combined-seed-0.json").unlink()
    stamps = {p: p.stat().st_mtime_ns for p in cache.rglob("*.json")}
    again = compare(get_system("pendubot"), ["tvlqr"], out=tmp_path, seeds=(0, 1, 2), animations=False)
    assert again.computed == ("tvlqr",) and again.records[0].figures["combined"]["success_fraction"] == expected
    assert {p for p in cache.rglob("*.json") if stamps.get(p) != p.stat().st_mtime_ns} == {
        cache / "tvlqr" / "combined-seed-0.json"
    }
    frame = more.to_frame()
    ours = frame[frame["Controller"] == "tvlqr"].iloc[0]
    per_seed = [more.records[0].robustness_seeds[s]["overall"] for s in ("0", "1", "2")]
    assert ours["Overall Robustness Score"] == pytest.approx(np.mean(per_seed), abs=1e-12)
    low, high = ours["Overall Robustness Score low"], ours["Overall Robustness Score high"]
    assert low < ours["Overall Robustness Score"] < high and ours["Seeds"] == "0 1 2"
    assert ours["Platform"] and "numpy" in ours["Platform"]
    assert ours["Combined [%]"] == pytest.approx(100 * more.records[0].figures["combined"]["success_fraction"])
    published = frame[frame["Source"] == "published"]
    assert len(published) == 7 and published["Controller"].str.endswith("(published)").all()
    assert (tmp_path / "pendubot" / "leaderboard.md").read_text().count("(published)") == 7
    # the unseeded tests ran once (seed 0's compare) and were merged into seed 2's grid: the same runs as a grid
    full = wb.robustness("tvlqr", "pendubot", seed=2)
    assert full.scores.overall == per_seed[2]
    assert load_robustness_runs(folder, (2,))[2] == json.loads(json.dumps(full.to_json()))["runs"]


def test_paired_difference_on_controllers_that_differ_and_on_a_copy(tmp_path, plugins):
    """Neighbours on the board are tested by a paired bootstrap on the runs of their shared seeds (a fresh compare
    keeps every run's success): a controller against a copy of itself is not significantly different (the
    differences are all zero), one that never swings up is."""
    import workbench as wb

    board = compare(get_system("pendubot"), ["tvlqr", wb.make("tvlqr", "pendubot"), f"{plugins}:Zero"], out=tmp_path,
                    seeds=(0, 1, 2), animations=False, published=False)  # fmt: skip
    frame = board.to_frame().query("Source != 'reference'").set_index("Controller")
    copy = [c for c in frame.index if c not in ("tvlqr", f"{plugins}:Zero")][0]
    first, second = (copy, "tvlqr") if frame.loc[copy, "Rank"] < frame.loc["tvlqr", "Rank"] else ("tvlqr", copy)
    assert frame.loc[first, "≈ Next"] == "≈" and frame.loc[first, "Next p"] == 1.0  # identical on every run
    assert frame.loc[first, "Next Test"] == frame.loc[second, "Next Test"] == "paired"
    assert frame.loc[second, "≈ Next"] == "" and frame.loc[second, "Next p"] < 0.01  # against Zero


def test_an_objects_code_starts_at_the_projects_loaded_files_not_the_environments():
    """An object is never cached, so its part lists every project file that is loaded; the environment's modules
    (thousands, when the virtual environment sits in the project) are not parsed."""
    import workbench as wb
    from workbench.record_cache import NOT_DEPENDENCIES, ROOT, Built

    roots = Built(wb.make("tvlqr", "pendubot"), get_system("pendubot")).roots()
    assert any(Path(p).name == "tvlqr.py" for p in roots)
    assert all(Path(p).relative_to(ROOT).parts[0] not in NOT_DEPENDENCIES for p in roots)


def test_a_compare_elsewhere_starts_from_the_committed_board_s_parts_and_never_writes_it(tmp_path):
    from workbench.comparison import _start_from_committed

    committed = tmp_path / "reports"
    (committed / "pendubot" / "cache" / "lqr").mkdir(parents=True)
    (committed / "pendubot" / "cache" / "lqr.json").write_text("{}")
    (committed / "pendubot" / "cache" / "lqr" / "seed-0.json").write_text("{}")
    (committed / "pendubot" / "lqr").mkdir()
    (committed / "pendubot" / "lqr" / "trajectory.csv.gz").write_bytes(b"x")
    before = sorted(p.relative_to(committed) for p in committed.rglob("*"))
    mine = tmp_path / "mine" / "pendubot"
    (mine / "cache").mkdir(parents=True)
    (mine / "cache" / "tvlqr.json").write_text('{"own": 1}')
    (committed / "pendubot" / "cache" / "tvlqr.json").write_text('{"committed": 1}')

    copied = _start_from_committed(mine, ["lqr", "tvlqr", "x.py:Plug"], committed=committed)
    assert copied == ["lqr"]  # tvlqr has its own part there; the plug-in has none committed
    assert (mine / "cache" / "lqr" / "seed-0.json").is_file() and (mine / "lqr" / "trajectory.csv.gz").is_file()
    assert (mine / "cache" / "tvlqr.json").read_text() == '{"own": 1}'
    assert sorted(p.relative_to(committed) for p in committed.rglob("*") if p.name != "tvlqr.json") == before
    assert _start_from_committed(committed / "pendubot", ["lqr"], committed=committed) == []  # itself: nothing


def test_a_v2_board_carries_the_limit_of_the_performance_score_as_a_reference_row(tmp_path, plugins):
    """The acrobot's board has one reference row, first and not ranked: the shipped limit of the RealAI score,
    no robustness, final score or combined test; the markdown, the terminal board and the site say n/a and what
    it is. A board under another plant torque has none (it would not be that bound's limit)."""
    from rich.console import Console

    from workbench.leaderboard import terminal_board
    from workbench.suites.v2.score_limit import limit_reference_row

    board = compare(get_system("acrobot"), [f"{plugins}:Zero"], out=tmp_path, robustness=False, animations=False)
    frame = board.to_frame()
    limit = limit_reference_row(get_system("acrobot")).score
    reference = frame[frame["Source"] == "reference"]
    assert len(reference) == 1 and frame.index[frame["Source"] == "reference"][0] == 0
    row = reference.iloc[0]
    assert row["Controller"] == "performance limit" and row["RealAI Score"] == pytest.approx(limit)
    assert row["RealAI Score"] == pytest.approx(0.713247, abs=1e-6) and row["Seeds"] == "-"
    assert all(math.isnan(row[c]) for c in ("Final Score", "Overall Robustness Score", "Model [%]", "Combined [%]"))
    assert frame["Rank"].isna().iloc[0] and list(frame["Rank"][1:]) == [1]  # the entry is ranked first
    assert "performance limit" not in (*board.reused, *board.computed)  # shipped figures: nothing cached
    csv = (tmp_path / "acrobot" / "leaderboard.csv").read_text().splitlines()
    assert csv[1].startswith(",performance limit,reference,") and csv[2].startswith("1,")
    md = board.leaderboard_md.read_text()
    assert "| n/a    | performance limit " in md and "estimate of its limit from below" in md
    assert "python -m benchmarks.v2_score_limit --system acrobot" in md
    records = json.loads((tmp_path / "acrobot" / "records.json").read_text())
    assert [r["source"] for r in records if r["controller"] == "performance limit"] == ["reference"]
    site = (tmp_path / "index.html").read_text()
    assert 'data-source="reference"' in site and "not ranked: a reference row" in site
    assert f"best of {limit_reference_row(get_system('acrobot')).meta['starts']} starts" in site  # the note
    console = Console(width=200, record=True)
    console.print(terminal_board(frame))
    assert any(line.split()[:3] == ["n/a", "performance", "limit"] for line in console.export_text().splitlines())
    other = compare(get_system("acrobot"), [f"{plugins}:Zero"], out=tmp_path / "5nm", robustness=False,
                    animations=False, bound=5.0)  # fmt: skip
    assert "reference" not in set(other.to_frame()["Source"])
