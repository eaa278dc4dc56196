"""``hil report``: the page of a ``hil reproduce``-shaped folder (000's P2P rows, recorded with
the direct engine) parsed back: every picture embedded, nothing fetched, the texts escaped, the
metrics and the document's table; rendered by a real browser where one is installed."""

from __future__ import annotations

import base64
import html
import re
import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path

import pytest
from click.testing import CliRunner

from hil.analysis.report import analyze
from hil.cli.main import cli
from hil.recording.reader import read_recording
from hil.report.reproduce import MISSING
from hil.sweep.ballscrew_matrix import BALLSCREW_EXPERIMENTS
from tests.conftest import P2P_TRIALS as TRIALS

TITLE = "P2P <stop> & friends"
PNG = b"\x89PNG\r\n\x1a\n"


class _Page(HTMLParser):
    """The tags and attributes of a page, and its text."""

    def __init__(self) -> None:
        super().__init__()
        self.tags: list[tuple[str, dict[str, str | None]]] = []
        self.text: list[str] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        self.tags.append((tag, dict(attrs)))

    def handle_data(self, data: str) -> None:
        self.text.append(data)


@pytest.fixture(scope="module")
def page(p2p_recordings: list[Path], tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """A reproduce-shaped folder with the P2P rows' recordings, and its report page."""
    folder = p2p_recordings[0].parent
    out = tmp_path_factory.mktemp("report") / "report.html"
    result = CliRunner().invoke(cli, ["report", str(folder), "--out", str(out), "--title", TITLE])
    assert result.exit_code == 0, result.output
    return folder, out


def test_the_page_embeds_every_picture_and_fetches_nothing(page: tuple[Path, Path]) -> None:
    _, out = page
    text = out.read_text(encoding="utf-8")
    parsed = _Page()
    parsed.feed(text)
    parsed.close()
    tags = [t for t, _ in parsed.tags]
    assert "script" not in tags and "link" not in tags and "iframe" not in tags
    for _, attrs in parsed.tags:
        for name in ("src", "href"):
            value = attrs.get(name) or ""
            assert not re.match(r"\s*(https?:)?//", value), value
    assert not re.search(r"url\(|@import", text)  # nothing fetched from the style either
    images = [attrs for tag, attrs in parsed.tags if tag == "img"]
    # two recordings x (error, zoom, forces) and the two overlays
    assert len(images) == 2 * 3 + 2
    for attrs in images:
        src = attrs["src"] or ""
        assert src.startswith("data:image/png;base64,")
        data = base64.b64decode(src.split(",", 1)[1], validate=True)
        assert data.startswith(PNG) and len(data) > 10_000
    names = {attrs["alt"] for attrs in images}
    assert names == {f"{t}.{k}" for t in TRIALS for k in ("error", "zoom", "forces")} | {
        "overlay.error",
        "overlay.zoom",
    }
    # the title is text, escaped, not markup
    assert "<stop>" not in text and html.escape(TITLE) in text
    assert TITLE in "".join(parsed.text)


def test_the_page_shows_settings_metrics_and_the_documents_table(page: tuple[Path, Path]) -> None:
    folder, out = page
    text = "".join(_parse(out).text)
    for trial in TRIALS:
        analysis = analyze(read_recording(folder / f"{trial}.mcap"))
        region = next(z for z in analysis.zero_velocity.each if z.pattern == "P2P")
        assert region.peak_error_m is not None
        assert f"P2P {region.peak_error_m * 1e6:.1f} µm" in text  # the metrics table
        peak = analysis.tracking.peak_position_error_m
        assert peak is not None and f"{peak * 1e6:.2f} µm" in text
    assert "ballscrew-x" in text and "direct" in text and "sinc" in text  # settings
    assert "peak position error" in text and "µm" in text and "mm/s" in text
    # the reproduce table: our P2P figures beside 000's 3.86 and 1.55 µm, the other rows
    # missing from the folder reported as such, and the checks marked
    table = re.search(r"<pre>(.*?)</pre>", out.read_text(encoding="utf-8"), re.S)
    assert table is not None
    rows = html.unescape(table.group(1)).splitlines()
    documented = {r.trial: r for r in BALLSCREW_EXPERIMENTS}
    assert sum(MISSING in line for line in rows) == len(documented) - len(TRIALS)
    p2p_rows = [line for line in rows if line.startswith("P2P")]
    assert len(p2p_rows) == 2
    for line, trial in zip(p2p_rows, TRIALS, strict=True):
        assert f"{documented[trial].position_um:g}" in line.split()
    # with rows missing, the statements are not judged (a missing row is no failed check)
    source = out.read_text(encoding="utf-8")
    assert 'class="holds"' not in source and 'class="fails"' not in source
    assert f"{len(documented) - len(TRIALS)} of {len(documented)} rows have no recording" in text


def test_a_recording_run_with_other_options_is_no_row_of_the_documents_table(
    p2p_recordings: list[Path], tmp_path: Path
) -> None:
    """A file named after a matrix trial but recorded with another compensator (an option on
    the command line) is shown as a recording, not as the document's row."""
    from hil.plots.series import read_series
    from hil.report.reproduce import reproduction
    from hil.trial.direct import run_direct
    from hil.trial.prepare import prepare_trial
    from hil.trial.spec import load_trial

    as_shipped = [read_series(p) for p in p2p_recordings]
    assert reproduction(as_shipped) is not None
    changed = load_trial("ballscrew-x-p2p-none").with_overrides(duration=0.2)
    path = tmp_path / "ballscrew-x-p2p-none.mcap"
    run_direct(prepare_trial(changed, output=path), record=True)
    assert reproduction([read_series(path), as_shipped[1]]) is None


def _parse(path: Path) -> _Page:
    parsed = _Page()
    parsed.feed(path.read_text(encoding="utf-8"))
    return parsed


def _browser() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        found = shutil.which(name)
        if found:
            return found
    return None


def test_a_headless_browser_renders_the_page_with_its_pictures(
    page: tuple[Path, Path], tmp_path: Path
) -> None:
    browser = _browser()
    if browser is None:
        pytest.skip("no chromium, chromium-browser or google-chrome on PATH")
    _, out = page
    # a copy that counts the pictures the browser decoded and laid out (the page itself has
    # no script): complete, with their pixels, and drawn wider than 300 px
    probe = tmp_path / "probe.html"
    counter = (
        "<script>window.onload = () => { const shown = [...document.images].filter(i =>"
        " i.complete && i.naturalWidth > 0 && i.getBoundingClientRect().width > 300).length;"
        " document.body.insertAdjacentHTML('beforeend', '<p id=shown>' + shown + ' of '"
        " + document.images.length + '</p>'); };</script>"
    )
    probe.write_text(out.read_text(encoding="utf-8").replace("</body>", counter + "</body>"))
    dom = subprocess.run(
        [browser, "--headless", "--no-sandbox", "--disable-gpu", "--window-size=1100,1400",
         "--dump-dom", probe.as_uri()],
        capture_output=True, text=True, timeout=120, check=True,
    )  # fmt: skip
    assert '<p id="shown">8 of 8</p>' in dom.stdout, dom.stdout[-300:]
    assert "peak position error" in dom.stdout
