"""`vfray view` end to end in headless Chromium (playwright): the server as a subprocess on a free port; the
page without the secret shows nothing; with it, a first frame, a drag that changes the image, the opacity
curve edited, a bad value refused on the page, the array and the colormap switched, the stats read, and
Ctrl-C ending the server's process group. Skipped, with the reason, where Chromium or playwright is
missing."""

import os
import re
import shutil
import signal
import subprocess
import sys
import time

import meshio
import numpy as np
import pytest

import meshgen

FRAME_DEADLINE_MS = 120_000   # a cold kernel build adds seconds; no latency is asserted


def chromium_binary():
    """The real Chromium binary (Debian's `chromium` command is a shell wrapper playwright cannot drive), or
    None."""
    for path in (os.environ.get("VFRAY_CHROMIUM"), "/usr/lib/chromium/chromium", "/usr/lib/chromium-browser/chromium",
                 shutil.which("chromium-browser"), shutil.which("google-chrome")):
        if path and os.path.isfile(path) and os.access(path, os.X_OK) and not _is_script(path):
            return path
    return None


def _is_script(path) -> bool:
    with open(path, "rb") as f:
        return f.read(2) == b"#!"


pytest.importorskip("playwright.sync_api", reason="playwright is not installed (pip install 'vfray[test]')")
pytest.importorskip("trame", reason="the viewer's packages are not installed (pip install 'vfray[view]')")
CHROMIUM = chromium_binary()
pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="no Chromium binary (apt-get install chromium)")


@pytest.fixture(scope="session")
def browser_type_launch_args():
    """pytest-playwright's launch arguments: the system's Chromium, unsandboxed (CI runs as root)."""
    return {"executable_path": CHROMIUM, "args": ["--no-sandbox"]}


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    """`vfray view` on a two-array mesh as a subprocess in its own process group; yields its URL."""
    pts, tets = meshgen.block_with_hole(6, 3)
    path = tmp_path_factory.mktemp("browser") / "hole.vtu"
    meshio.write(str(path), meshio.Mesh(pts, [("tetra", tets)],
                                        point_data={"f": np.sin(3 * pts[:, 0]) + pts[:, 1], "g": pts[:, 2] ** 2}))
    proc = subprocess.Popen([sys.executable, "-m", "vfray", "view", str(path), "--no-browser", "--port", "0",
                             "--width", "160", "--height", "128"], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, start_new_session=True)
    url, lines = None, []
    for line in proc.stdout:
        lines.append(line)
        if m := re.search(r"at (http://127\.0\.0\.1:\d+/\?secret=\S+)", line):
            url = m.group(1)
            break
    try:
        assert url, "".join(lines)
        yield url, proc
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGINT)   # Ctrl-C: the viewer stops cleanly
            try:
                proc.wait(30)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()


def _frames(page) -> int:
    """The version of the newest view state the page has heard of (`latest`)."""
    return page.evaluate("() => window.trame.state.get('latest')")


def _wait_full_frame_after(page, n: int) -> None:
    """Until a full frame of a state newer than version N is on screen (`shown`, the frame's version, has
    caught up with `latest`, the newest state's)."""
    page.wait_for_function(f"() => {{ const s = window.trame?.state; if (!s?.get) return false;"
                           f" const latest = s.get('latest');"
                           f" return latest > {n} && s.get('shown') >= latest && s.get('full'); }}",
                           timeout=FRAME_DEADLINE_MS)


def _image(page) -> bytes:
    return page.locator("#vfray-image img").first.screenshot()


def test_the_page_without_the_secret_shows_nothing(server, page):
    url, _ = server
    page.goto(url.split("?")[0])
    page.wait_for_timeout(3000)
    assert page.evaluate("() => !document.querySelector('#vfray-image img')?.naturalWidth")
    assert not page.locator("#vfray-stats").count() or "rays" not in page.inner_text("#vfray-stats")


def test_the_page_orbits_edits_switches_and_stops(server, page):
    url, proc = server
    page.goto(url)
    _wait_full_frame_after(page, -1)
    page.wait_for_function("() => { const i = document.querySelector('#vfray-image img');"
                           " return i && i.naturalWidth === 160 && i.naturalHeight === 128; }",
                           timeout=FRAME_DEADLINE_MS)
    first = _image(page)

    box = page.locator("#vfray-image").bounding_box()
    x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    n = _frames(page)
    page.mouse.move(x, y)
    page.mouse.down()
    for i in range(1, 8):
        page.mouse.move(x + 15 * i, y + 4 * i)
        page.wait_for_timeout(30)
    page.mouse.up()
    _wait_full_frame_after(page, n)
    assert _image(page) != first

    def changed(act) -> bytes:
        n, before = _frames(page), _image(page)
        act()
        _wait_full_frame_after(page, n)
        after = _image(page)
        assert after != before
        return after

    def drag(dx, dy, shift=False):
        if shift:
            page.keyboard.down("Shift")
        page.mouse.move(x, y)
        page.mouse.down()
        page.mouse.move(x + dx, y + dy, steps=4)
        page.mouse.up()
        if shift:
            page.keyboard.up("Shift")

    changed(lambda: (page.mouse.move(x, y), page.mouse.wheel(0, -240)))   # zoom
    changed(lambda: drag(-40, -20, shift=True))                           # pan
    named = changed(lambda: page.get_by_role("button", name="+x", exact=True).click())
    changed(lambda: drag(60, 10))
    assert changed(lambda: page.click("#vfray-reset")) == named           # back to the named view, exactly

    n = _frames(page)   # the opacity curve, as the editor reports it: the whole array in data units
    page.evaluate("() => { const lo = window.trame.state.get('scalar_range')[0],"
                  " hi = window.trame.state.get('scalar_range')[1];"
                  " window.trame.state.set('opacity_nodes', [[lo, 0.0], [(lo + hi) / 2, 0.9], [hi, 0.0]]); }")
    _wait_full_frame_after(page, n)
    assert "--tf" in page.input_value("#vfray-command")

    page.evaluate("() => window.trame.state.set('opacity_nodes', [[0, 'NaN']])")   # refused, shown, survived
    page.wait_for_function("() => document.querySelector('#vfray-message')?.textContent.includes('finite')",
                           timeout=FRAME_DEADLINE_MS)
    assert proc.poll() is None

    for key, value in (("array", "g"), ("cmap", "plasma")):
        n = _frames(page)
        before = _image(page)
        page.evaluate(f"() => window.trame.state.set('{key}', '{value}')")
        _wait_full_frame_after(page, n)
        assert _image(page) != before, key
    assert "--scalar g" in page.input_value("#vfray-command")
    n = _frames(page)
    page.evaluate("() => window.trame.state.set('precision', 'double')")   # a Renderer in float64 swapped in
    page.wait_for_function("() => document.querySelector('#vfray-command')?.value.includes('--precision double')",
                           timeout=FRAME_DEADLINE_MS)
    _wait_full_frame_after(page, n)

    for button, magic in (("png", b"\x89PNG"), ("exr", b"\x76\x2f\x31\x01"), ("tf", b'{"color"')):
        with page.expect_download(timeout=FRAME_DEADLINE_MS) as download:   # made on demand, not on disk there
            page.click(f"#vfray-save-{button}")
        with open(download.value.path(), "rb") as f:
            assert f.read(len(magic)) == magic, button

    other = page.context.new_page()   # a second tab shares the one state
    other.goto(url)
    _wait_full_frame_after(other, -1)
    assert other.evaluate("() => [window.trame.state.get('array'), window.trame.state.get('cmap')]") == ["g", "plasma"]
    other.close()
    stats = page.inner_text("#vfray-stats")
    assert re.search(r"160x128 full \d+ ms, [\d,]+ rays, [\d.]+ M cell steps/s, [\d.]+ fps", stats), stats

    os.killpg(proc.pid, signal.SIGINT)   # Ctrl-C: a clean stop, and the whole process group is gone
    assert proc.wait(30) == 0
    time.sleep(0.5)
    with pytest.raises(ProcessLookupError):
        os.killpg(proc.pid, 0)
