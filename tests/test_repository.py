"""The repository stays lean: no large tracked file outside the shipped policies, and budgets for runs/ and reports/.

Sizes are those of the tracked files (``git ls-files``) as they stand in the work tree; a tracked file deleted
from the work tree (pruned, not yet committed) counts as gone. Outside a git checkout (an sdist, an installed
package) the tests skip.
"""

import subprocess
from pathlib import Path, PurePosixPath

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: A tracked file larger than this must be a shipped policy (the SB3 zip of a [256, 256] SAC is 3 MB).
LARGE_FILE = 5_000_000

#: Where large tracked files are allowed: the shipped policies (what the registered controllers load).
ALLOWED_LARGE = ("controllers/data/policies/",)

#: Budgets [bytes] of the tracked files under runs/ and reports/. runs/ holds 7.9 MB after the pruning of issue
#: 21 (config, logs and curves of the runs behind shipped policies, the latest checkpoint of each run in
#: progress, their start policies); 15 MB leaves room for three more runs in progress at the 2 MB checkpoint
#: limit with their logs, while one unpruned SNES run of the old kind (11.3 MB checkpoint) or the 179 MB of
#: the unpruned runs/ fail it. reports/ (generated GIFs, plots and tables) holds 26.0 MB with three v2-type boards
#: of 14 entries or fewer, the cart-pole's and two v3 boards (7.9 MB full-rate performance trajectories, 6.2 MB GIFs,
#: 6.3 MB plots, 4.7 MB grid runs); 27 MB leaves room for one more entry per board, and fails if a few large
#: animations or full-rate 60 s runs are committed by mistake. Raised to 29.5 MB for two things that grew it: the
#: resampled grid's held-out seeds and the bootstrap intervals (every v2 entry's five resampled parts, 0.3 MB, and
#: records.json twice as large, 0.2 MB; 27.3 MB then) and one more entry on each v2 board (0.8 MB each: full-rate
#: run, GIF, plots, cached parts; 28.9 MB with them). The next saving: thinner GIFs (a third of the 6.2 MB).
BUDGETS = {"runs": 15_000_000, "reports": 29_500_000}


def _tracked_sizes() -> dict[str, int]:
    try:
        inside = subprocess.run(["git", "rev-parse", "--is-inside-work-tree"], cwd=ROOT, capture_output=True,
                                text=True, timeout=60)  # fmt: skip
    except (OSError, subprocess.TimeoutExpired):
        pytest.skip("git is not available")
    if inside.returncode != 0 or inside.stdout.strip() != "true":
        pytest.skip("not a git checkout")
    listing = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True, timeout=60)
    sizes = {}
    for name in listing.stdout.decode().split("\0"):
        path = ROOT / name
        if name and path.is_file():  # a tracked file deleted from the work tree is on its way out
            sizes[name] = path.stat().st_size
    return sizes


def test_no_large_tracked_file_outside_the_shipped_policies():
    large = {name: size for name, size in _tracked_sizes().items() if size > LARGE_FILE}
    offending = sorted(name for name in large if not name.startswith(ALLOWED_LARGE))
    assert not offending, (
        f"tracked files over {LARGE_FILE / 1e6:.0f} MB outside {', '.join(ALLOWED_LARGE)}: "
        + ", ".join(f"{n} ({large[n] / 1e6:.1f} MB)" for n in offending)
        + " -- keep checkpoints and replay buffers out of git (runs/README.md says what a run keeps)"
    )


@pytest.mark.parametrize("folder", sorted(BUDGETS))
def test_tracked_runs_and_reports_stay_within_their_budget(folder):
    sizes = _tracked_sizes()
    inside = {name: size for name, size in sizes.items() if PurePosixPath(name).parts[0] == folder}
    total = sum(inside.values())
    print(
        f"tracked under {folder}/: {total / 1e6:.2f} MB in {len(inside)} files (budget {BUDGETS[folder] / 1e6:.0f} MB)"
    )
    largest = sorted(inside, key=inside.__getitem__, reverse=True)[:5]
    assert total <= BUDGETS[folder], (
        f"tracked files under {folder}/ total {total / 1e6:.2f} MB, over the {BUDGETS[folder] / 1e6:.0f} MB budget; "
        "largest: " + ", ".join(f"{n} ({inside[n] / 1e6:.2f} MB)" for n in largest)
    )
