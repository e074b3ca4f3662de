"""Decision equivalence: digests of mcts episodes' event logs, to compare two revisions.

A refactor of the planner must leave its decisions unchanged, byte for byte. This
script runs mcts episodes on urban and on final_event_07 (imported from the shared
SubT data), writes each episode's event log (the SimPy world's log, as
``ctaf simulate --log``) and records a SHA-256 digest per log. Run it at the base
revision with ``--out``, then at the new one with ``--check`` against that file.

The header line's ``scenario`` entry (a file path, which differs between clones) is
left out of the digest; everything else in the log counts.

Usage:
    python benchmarks/decision_equivalence.py --out base.json [--urban 200 --fe07 24]
    python benchmarks/decision_equivalence.py --check base.json [--workers 2]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys
import tempfile
from pathlib import Path

from ctaf.experiments.runner import run_episodes
from ctaf.world.scenario import load_scenario, parse_scenario

def _subt_data() -> Path:
    """$CTAF_SUBT_DATA, else ../shared next to the repository (as tests/conftest.py)."""
    if os.environ.get("CTAF_SUBT_DATA"):
        return Path(os.environ["CTAF_SUBT_DATA"])
    repo = Path(__file__).resolve().parents[1]
    for candidate in (repo.parent / "shared" / "data" / "subt", Path("/work/shared/data/subt")):
        if candidate.exists():
            return candidate
    return repo.parent / "shared" / "data" / "subt"


FE07 = _subt_data() / "worlds" / "final_event" / "07" / "final_event_07.dot"


def fe07_scenario(dot: Path = FE07):
    """final_event_07 with the importer's default team (7 robots)."""
    from ctaf.world.subt import import_subt
    data, _ = import_subt(dot)
    return parse_scenario(data, str(dot))


def log_digest(path: Path) -> str:
    """SHA-256 of an event log, the header's scenario path left out."""
    lines = path.read_text().splitlines()
    header = json.loads(lines[0])
    header.pop("scenario", None)
    h = hashlib.sha256(json.dumps(header, sort_keys=True).encode())
    for line in lines[1:]:
        h.update(b"\n" + line.encode())
    return h.hexdigest()


def episode_digests(scenario, episodes: int, seed: int = 0, workers: int = 1) -> list[str]:
    """Digests of ``episodes`` mcts episodes' logs (episode order)."""
    with tempfile.TemporaryDirectory() as tmp:
        run_episodes(scenario, "mcts", episodes, seed, workers, log_dir=tmp)
        return [log_digest(p) for p in sorted(Path(tmp).glob("*.jsonl"))]


def all_digests(n_urban: int, n_fe07: int, workers: int) -> dict[str, list[str]]:
    return {"urban": episode_digests(load_scenario("urban"), n_urban, workers=workers),
            "final_event_07": episode_digests(fe07_scenario(), n_fe07, workers=workers)}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    what = p.add_mutually_exclusive_group(required=True)
    what.add_argument("--out", help="write the digests here (JSON)")
    what.add_argument("--check", help="compare with digests written by --out")
    p.add_argument("--urban", type=int, default=200, help="urban episodes (default 200)")
    p.add_argument("--fe07", type=int, default=24, help="final_event_07 episodes (default 24)")
    p.add_argument("--workers", type=int, default=1)
    args = p.parse_args(argv)
    if args.check:
        base = json.loads(Path(args.check).read_text())
        new = all_digests(len(base["urban"]), len(base["final_event_07"]), args.workers)
        same = True
        for world, digests in base.items():
            diff = [k for k, (a, b) in enumerate(zip(digests, new[world])) if a != b]
            print(f"{world}: {len(digests) - len(diff)}/{len(digests)} episodes identical"
                  + (f"; differ: {diff[:10]}" if diff else ""))
            same &= not diff
        return 0 if same else 1
    digests = all_digests(args.urban, args.fe07, args.workers)
    Path(args.out).write_text(json.dumps(digests, indent=1) + "\n")
    print(f"wrote {args.out}: {len(digests['urban'])} urban, "
          f"{len(digests['final_event_07'])} final_event_07 digests")
    return 0


if __name__ == "__main__":
    sys.exit(main())
