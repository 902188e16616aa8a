"""The viewer's typical pages, their screenshots and how long they take to open.

    python scripts/view_pages.py screenshots [--out docs/images]
    python scripts/view_pages.py bench [--repeats 5]

Both write the same pages with ``herd view`` (the binary given by --herd) into a scratch
folder, from committed runs:

- ``side-by-side``: RL+IL against RL+HER+CL (Table I's seed 0) on test case 54 (where their
  times differ most of the first 100), annotated;
- ``ppo``: the PPO run of the paper's world on test case 3 (its distribution and value);
- ``failures``: the folder of records ``herd simulate --record`` writes for the PPO run's
  first 25 test cases, as an index (its Collisions and Timeouts);
- ``curves``: the learning curves of RL+IL and RL+HER+CL overlaid (10,000 and 20,000
  training episodes).

``screenshots`` opens each in headless Chromium (Debian's, driven by Playwright) and saves
PNGs (docs/images/view-*.png, shown in the README). ``bench`` reports each page's size and
the time from navigation to the viewer's first drawing (``window.herdView.ready``), the
median of --repeats fresh loads: a benchmark, not a test.
"""

from __future__ import annotations

import argparse
import pathlib
import shutil
import statistics
import subprocess
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


def pages(herd: str, scratch: pathlib.Path) -> dict[str, pathlib.Path]:
    t1 = ROOT / "results" / "table1"
    demo, hercl = t1 / "rl-demo-seed0", t1 / "rl-her-cl-seed0"
    records = scratch / "records"
    ppo = ROOT / "results" / "ppo" / "paper-seed0"
    subprocess.run(
        [herd, "simulate", "--policy", "learned", "--model", ppo, "--episodes", "25", "--record", records],
        check=True,
        capture_output=True,
    )
    made = {
        "side-by-side": [demo, hercl, "--case", "54"],
        "ppo": [ppo, "--case", "3"],
        "failures": [records],
        "curves": [demo, hercl],
    }
    out = {}
    for name, args in made.items():
        path = scratch / f"{name}.html"
        subprocess.run([herd, "view", *map(str, args), "--out", path], check=True, capture_output=True)
        out[name] = path
    return out


def browser(p):  # type: ignore[no-untyped-def]
    exe = shutil.which("chromium")
    if exe is None:
        raise SystemExit("needs Debian's chromium (apt-get install chromium)")
    return p.chromium.launch(executable_path=exe, args=FLAGS)


def screenshots(made: dict[str, pathlib.Path], out: pathlib.Path) -> None:
    from playwright.sync_api import sync_playwright

    out.mkdir(parents=True, exist_ok=True)
    # What each view is shown at: a step of the episode, or the curves' tab.
    setup = {
        "side-by-side": "herdView.seek(24)",
        "ppo": "herdView.seek(12)",
        "curves": "herdView.tab('curves')",
    }
    with sync_playwright() as p:
        b = browser(p)
        for name, page_path in made.items():
            page = b.new_page(viewport={"width": 1400, "height": 860})
            page.goto(page_path.as_uri())
            page.wait_for_function("window.herdView && window.herdView.ready")
            if name == "failures":
                page.evaluate("document.querySelector('input[value=failures]').click()")
                page.locator("#cases li").first.click()
                page.evaluate("herdView.seek(herdView.lastFrame() - 2)")
            else:
                page.evaluate(setup[name])
            target = out / f"view-{name}.png"
            page.screenshot(path=str(target))
            page.close()
            print(f"wrote {target}")
        b.close()


def bench(made: dict[str, pathlib.Path], repeats: int) -> None:
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = browser(p)
        print(f"{'page':14} {'size':>9} {'open (median of ' + str(repeats) + ')':>22}")
        for name, page_path in made.items():
            times = []
            for _ in range(repeats):
                ctx = b.new_context(viewport={"width": 1400, "height": 860})
                page = ctx.new_page()
                start = time.perf_counter()
                page.goto(page_path.as_uri())
                page.wait_for_function("window.herdView && window.herdView.ready")
                times.append(time.perf_counter() - start)
                ctx.close()
            size = page_path.stat().st_size
            print(f"{name:14} {size / 1e6:>7.2f} MB {statistics.median(times) * 1000:>18.0f} ms")
        b.close()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("what", choices=["screenshots", "bench"])
    ap.add_argument("--herd", default=str(ROOT / "target" / "release" / "herd"))
    ap.add_argument("--out", default=str(ROOT / "docs" / "images"))
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        made = pages(args.herd, pathlib.Path(tmp))
        if args.what == "screenshots":
            screenshots(made, pathlib.Path(args.out))
        else:
            bench(made, args.repeats)


if __name__ == "__main__":
    main()
