"""Write every example's replay, time it, and screenshot it for docs/viewer.md.

    python docs/make_replays.py [OUT]   # replays into OUT (default a temporary folder)

Writes docs/replays/<example>.png (the replay paused half-way) and docs/replays/table.md
(file size, frames, the time to build and write the replay). Needs the viewer extra and
Chromium (apt-get install -y chromium).
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

from conmech.examples.registry import missing_extra, names, run_example
from conmech.viewer import screenshot, write_replay

DOCS = Path(__file__).parent / "replays"


def main(out: Path) -> None:
    DOCS.mkdir(exist_ok=True)
    out.mkdir(parents=True, exist_ok=True)
    rows = ["| example | simulated [s] | frames | size [MB] | build + write [s] |", "|---|---|---|---|---|"]
    for name in names():
        if missing_extra(name):
            continue
        res = run_example(name, plot=False)
        if res.scene is None:  # an example without a replay (e.g. ellipse-rotating: the scene's ellipse is fixed)
            continue
        t0 = time.perf_counter()
        info = write_replay(res.scene(), out / f"{name}.html")
        wall = time.perf_counter() - t0
        screenshot(info.path, DOCS / f"{name}.png", info.duration / 2, size=(800, 560))
        rows.append(f"| {name} | {info.duration:g} | {info.frames} | {info.bytes / 1e6:.2f} | {wall:.2f} |")
        print(rows[-1], flush=True)
    (DOCS / "table.md").write_text("\n".join(rows) + "\n")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp()))
