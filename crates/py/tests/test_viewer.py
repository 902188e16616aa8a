"""The episode viewer (``herd view``, ``herd.viz.view``) in a real browser: headless Chromium
(Debian's ``chromium``; scripts/test installs it where it can) driven by Playwright.

Each test writes a page, opens it from disk and reads back what the page holds through
``window.herdView`` (the state it last drew, not recomputed), against the records the page
was made from. Without a Chromium the tests are skipped, saying why.
"""

from __future__ import annotations

import io
import json
import math
import os
import pathlib
import re
import shutil
from collections.abc import Iterator
from typing import Any

import pytest

import herd
from conftest import RESULTS, ROOT

FIXTURES = pathlib.Path(__file__).parent / "fixtures"
CIRCLE = FIXTURES / "record_circle.json"
HEIGHT = FIXTURES / "record_small_height.json"
# Flags of a headless Chromium on a machine without network (see the module doc).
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


def chromium_path() -> str | None:
    found = os.environ.get("HERD_CHROMIUM") or shutil.which("chromium") or shutil.which("chromium-browser")
    return found


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    exe = chromium_path()
    if exe is None:
        pytest.skip("no Chromium on this machine: install Debian's chromium (scripts/test does where it can, as root)")
    sync_api = pytest.importorskip("playwright.sync_api", reason="playwright is in the test extra")
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=exe, args=FLAGS)
        yield b
        b.close()


@pytest.fixture
def page(browser: Any) -> Iterator[Any]:
    ctx = browser.new_context(viewport={"width": 1400, "height": 900})
    pg = ctx.new_page()
    errors: list[str] = []
    pg.on("pageerror", lambda e: errors.append(str(e)))
    yield pg
    ctx.close()
    assert errors == [], f"the page threw: {errors}"


def open_page(page: Any, path: pathlib.Path) -> None:
    page.goto(path.resolve().as_uri())
    page.wait_for_function("window.herdView && window.herdView.ready")


def page_data(path: pathlib.Path) -> dict[str, Any]:
    """The data the page carries, read from the HTML file as the page's script reads it."""
    html = path.read_text(encoding="utf-8")
    m = re.search(r'<script type="application/json" id="herd-data">(.*?)</script>', html, re.S)
    assert m is not None
    data: dict[str, Any] = json.loads(m.group(1))
    return data


def xy(kin: list[float]) -> list[float]:
    return [kin[0], kin[1]]


def test_seeking_shows_the_records_positions(page: Any, tmp_path: pathlib.Path) -> None:
    out = herd.viz.view(CIRCLE, out=tmp_path / "one.html")
    rec = json.loads(CIRCLE.read_text())
    open_page(page, out)
    view = "window.herdView"
    assert page.evaluate(f"{view}.lastFrame()") == len(rec["steps"])
    for k in [0, 1, 7, len(rec["steps"]) // 2, len(rec["steps"])]:
        page.evaluate(f"{view}.seek({k})")
        lane = page.evaluate(f"{view}.state()")["lanes"][0]
        frame = rec["frames"][k]
        assert lane["frame"] == k
        assert lane["t"] == frame["t"]
        assert lane["robot"][:2] == xy(frame["robot"])
        assert lane["humans"] == [xy(h) for h in frame["humans"]]
    # Past the end holds the last frame.
    page.evaluate(f"{view}.seek(10000)")
    assert page.evaluate(f"{view}.frame()") == len(rec["steps"])


def test_playing_reaches_the_last_step_and_shows_the_event(page: Any, tmp_path: pathlib.Path) -> None:
    out = herd.viz.view(HEIGHT, out=tmp_path / "play.html")
    rec = json.loads(HEIGHT.read_text())
    open_page(page, out)
    page.select_option("#speed", "8")
    page.click("#play")
    assert page.evaluate("window.herdView.playing()")
    page.wait_for_function("!window.herdView.playing()", timeout=20_000)
    state = page.evaluate("window.herdView.state()")
    lane = state["lanes"][0]
    assert state["frame"] == len(rec["steps"])
    assert lane["ended"] and lane["outcome"] == "Timeout"
    assert lane["robot"][:2] == xy(rec["frames"][-1]["robot"])
    status = page.locator(".lane .status").inner_text()
    assert "ended: Timeout" in status
    # A step's event is shown in its frame.
    danger = next((k for k, s in enumerate(rec["steps"]) if s["event"]["kind"] != "Nothing"), None)
    if danger is not None:
        page.evaluate(f"window.herdView.seek({danger})")
        assert rec["steps"][danger]["event"]["kind"] in page.locator(".lane .status").inner_text()


def test_two_runs_play_the_same_case_side_by_side_in_step(page: Any, tmp_path: pathlib.Path) -> None:
    runs = [RESULTS / "table1" / "rl-demo-seed0", RESULTS / "table1" / "rl-her-cl-seed0"]
    out = herd.viz.view(*runs, out=tmp_path / "side.html", case=0)
    data = page_data(out)
    recs = {e["source"]: e["record"] for e in data["episodes"]}
    assert sorted(recs) == ["rl-demo-seed0", "rl-her-cl-seed0"]
    open_page(page, out)
    groups = page.evaluate("window.herdView.groups()")
    assert len(groups) == 1 and groups[0]["sources"] == ["rl-demo-seed0", "rl-her-cl-seed0"]
    longest = max(len(r["steps"]) for r in recs.values())
    assert page.evaluate("window.herdView.lastFrame()") == longest
    for k in [0, 10, longest]:
        page.evaluate(f"window.herdView.seek({k})")
        lanes = page.evaluate("window.herdView.state()")["lanes"]
        assert [ln["source"] for ln in lanes] == ["rl-demo-seed0", "rl-her-cl-seed0"]
        for lane in lanes:
            rec = recs[lane["source"]]
            f = min(k, len(rec["steps"]))
            assert lane["frame"] == f
            assert lane["robot"][:2] == xy(rec["frames"][f]["robot"])
            assert lane["humans"] == [xy(h) for h in rec["frames"][f]["humans"]]
    # The policies' thoughts are on the page: SARL's attention and action values.
    ann = recs["rl-demo-seed0"]["steps"][0]["annotation"]
    assert len(ann["action_values"]) == 9 and math.isclose(sum(ann["attention"]), 1.0, rel_tol=1e-5)
    page.evaluate("window.herdView.seek(0)")
    assert "9 actions" in page.locator(".lane .thoughts").first.inner_text()


def test_a_ppo_policy_shows_its_distribution_and_value(page: Any, tmp_path: pathlib.Path) -> None:
    out = herd.viz.view(RESULTS / "ppo" / "paper-seed0", out=tmp_path / "ppo.html", case=3)
    rec = page_data(out)["episodes"][0]["record"]
    ann = rec["steps"][0]["annotation"]
    assert math.isclose(sum(ann["probs"]), 1.0, rel_tol=1e-5) and isinstance(ann["value"], float)
    open_page(page, out)
    text = page.locator(".lane .thoughts").inner_text()
    assert f"V(s) = {ann['value']:.3f}" in text


def test_a_folder_of_records_is_an_index_of_its_failures(page: Any, tmp_path: pathlib.Path) -> None:
    folder = FIXTURES / "records_orca"
    outcomes = {json.loads(f.read_text())["case"]: json.loads(f.read_text())["outcome"] for f in folder.glob("*.json")}
    out = herd.viz.view(folder, out=tmp_path / "index.html")
    open_page(page, out)
    assert page.locator("#cases li").count() == len(outcomes) == 4
    page.check('input[name="filter"][value="failures"]')
    items = page.locator("#cases li")
    failures = sorted(c for c, o in outcomes.items() if o != "ReachGoal")
    assert items.count() == len(failures) == 3
    assert [items.nth(k).inner_text().splitlines()[0] for k in range(3)] == [f"test case {c}" for c in failures]
    items.nth(1).click()
    lane = page.evaluate("window.herdView.state()")["lanes"][0]
    assert page.evaluate("window.herdView.state()")["group"] == f"test {failures[1]}"
    assert lane["outcome"] == "Collision" and lane["frame"] == 0


def test_a_bad_record_shows_its_error_on_the_page(page: Any, tmp_path: pathlib.Path) -> None:
    newer = json.loads(CIRCLE.read_text())
    newer["version"] = 99
    (tmp_path / "newer.json").write_text(json.dumps(newer))
    cut = json.loads(CIRCLE.read_text())
    del cut["frames"][3:]
    (tmp_path / "cut.json").write_text(json.dumps(cut))
    out = herd.viz.view(tmp_path / "newer.json", tmp_path / "cut.json", out=tmp_path / "bad.html")
    open_page(page, out)
    shown = page.locator("#messages").inner_text()
    assert page.locator("#messages").is_visible()
    assert "record format 99" in shown
    assert f"3 frames for {len(cut['steps'])} steps" in shown
    assert len(page.evaluate("window.herdView.messages()")) == 2


def test_a_page_whose_record_the_viewer_cannot_read_says_so(page: Any, tmp_path: pathlib.Path) -> None:
    # A page whose data was made by another writer: the viewer's own checks, not herd's.
    out = herd.viz.view(FIXTURES / "records_orca" / "test_0000.json", out=tmp_path / "edited.html")
    html = out.read_text(encoding="utf-8")
    assert html.count('"version":1') == 1
    html = html.replace('"version":1', '"version":7')
    out.write_text(html, encoding="utf-8")
    open_page(page, out)
    assert "record format 7, and this viewer reads up to 1" in page.locator("#messages").inner_text()


def test_a_run_still_training_shows_its_curves_so_far(page: Any, tmp_path: pathlib.Path) -> None:
    src = RESULTS / "table1" / "rl-demo-seed0"
    run = tmp_path / "training"
    run.mkdir()
    shutil.copy(src / "config.toml", run / "config.toml")
    lines = (src / "train.csv").read_text().splitlines(keepends=True)
    # 300 whole rows and one being written.
    (run / "train.csv").write_text("".join(lines[:301]) + lines[301][:7])
    out = herd.viz.view(run, out=tmp_path / "curves.html")
    open_page(page, out)
    charts = {c["key"]: c for c in page.evaluate("window.herdView.charts()")}
    assert charts["train.csv · success"]["points"] == [300]
    assert charts["train.csv · loss"]["runs"] == ["training"]
    # Hover values are the smoothed column: the last row's, with a window of 1.
    page.evaluate("document.getElementById('smooth').value = 1")
    page.dispatch_event("#smooth", "input")
    last = lines[300].strip().split(",")
    got = page.evaluate("window.herdView.valuesAt('train.csv · loss', 299)")
    assert got == [{"run": "training", "x": 299, "y": float(last[-1])}]


def test_screenshots_are_not_blank(page: Any, tmp_path: pathlib.Path) -> None:
    from PIL import Image

    out = herd.viz.view(HEIGHT, out=tmp_path / "shot.html")
    open_page(page, out)
    page.evaluate("window.herdView.seek(12)")
    png = page.locator(".lane canvas.world").screenshot()
    img = Image.open(io.BytesIO(png)).convert("RGB")
    colours = img.getcolors(maxcolors=1 << 20)
    assert colours is not None and len(colours) > 50
    background = max(colours)[0] / (img.width * img.height)
    assert background < 0.97, "the world canvas is (almost) one colour"


def test_herd_view_writes_a_page_from_the_command_line(tmp_path: pathlib.Path) -> None:
    exe = ROOT / "target" / "release" / "herd"
    if not exe.is_file():
        pytest.skip("target/release/herd is not built (cargo test --workspace --release builds it)")
    import subprocess

    out = tmp_path / "cli.html"
    done = subprocess.run([exe, "view", CIRCLE, "--out", out], capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr
    assert page_data(out)["episodes"][0]["record"] == json.loads(CIRCLE.read_text())
    missing = subprocess.run([exe, "view", tmp_path / "nope"], capture_output=True, text=True, check=False)
    assert missing.returncode == 2 and "no such file or folder" in missing.stderr


def test_view_refuses_bad_arguments(tmp_path: pathlib.Path) -> None:
    with pytest.raises(ValueError, match="at least one"):
        herd.viz.view(out=tmp_path / "x.html")
    with pytest.raises(ValueError, match="case"):
        herd.viz.view(CIRCLE, out=tmp_path / "x.html", case=-1)
    with pytest.raises(ValueError, match="no such file or folder"):
        herd.viz.view(tmp_path / "missing.json", out=tmp_path / "x.html")
