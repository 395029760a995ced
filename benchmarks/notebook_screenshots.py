"""Screenshots of executed notebooks as a browser shows them, to check their look by eye.

    python benchmarks/notebook_screenshots.py notebooks/07_your_own_captures.ipynb --out runs/screenshots
    python benchmarks/notebook_screenshots.py notebooks/05_residual_analysis.ipynb -p n_plants 4 --out runs/shots
    python benchmarks/notebook_screenshots.py notebooks/00_quickstart.ipynb --lab --out runs/screenshots

Each notebook is executed with papermill (``-p NAME VALUE`` overrides a parameter, the value read as
YAML; by default a notebook writes where its parameters say, under ``runs/notebooks/``; with
``--no-execute`` a notebook that already holds its outputs is taken as it is), saved as
``OUT/<name>.ipynb``, exported to ``OUT/<name>.html`` with nbconvert's lab template (nothing fetched
from the network: plotly.js is inlined once, MathJax and require.js left out) and screenshotted whole
by headless Chromium through the DevTools protocol: ``OUT/<name>.png`` and ``OUT/<name>_NN.png``,
parts of at most 1600 px to look at one by one. A plotly figure is drawn as JupyterLab's renderer
draws it: one without a layout height gets the renderer's 360 px, so a squeezed figure shows here.

``--lab`` also starts JupyterLab on ``OUT`` with the project's lab settings (``notebooks/.jupyter``,
as ``make lab``; ``--lab-config ''`` for JupyterLab's own defaults, to see what the settings change),
opens the executed notebook in a tall window, waits for the page to settle and writes
``OUT/lab_<name>.png``, then ``OUT/lab_<name>_NN.png`` with the notebook scrolled down a window at a
time: the real page, with JupyterLab's own plotly renderer.

The script fails (exit status 1, one line per finding) when a dialog is open on the JupyterLab page
(such as "Build Recommended") or an output of the executed notebook prints Open3D's WebVisualizer
banner. Needs Chromium (Debian: ``apt-get install -y chromium``; ``--chromium PATH`` otherwise).
"""

from __future__ import annotations

import argparse
import base64
import io
import json
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

import nbformat
import papermill
import plotly.io as pio
import websocket
import yaml
from nbconvert import HTMLExporter
from PIL import Image

ROOT = Path(__file__).resolve().parents[1]
LAB_CONFIG = ROOT / "notebooks" / ".jupyter"
PLOTLY_MIME = "application/vnd.plotly.v1+json"
RENDERER_DEFAULT_HEIGHT_PX = 360  # what JupyterLab's plotly renderer gives a figure without a height
PART_PX = 1600
BANNERS = ("WebVisualizer", "WebRTC GUI backend", "[Open3D INFO]")


def execute(notebook: Path, out: Path, parameters: dict) -> Path:
    """Run ``notebook`` with papermill (cwd: its folder) into ``out/<name>.ipynb``."""
    target = out / notebook.name
    papermill.execute_notebook(str(notebook), str(target), parameters=parameters, cwd=str(notebook.parent),
                               kernel_name="python3", progress_bar=False, log_output=False)
    return target


def banner_findings(nb) -> list[str]:
    """Cells whose printed output carries Open3D's WebVisualizer banner."""
    found = []
    for i, cell in enumerate(nb.cells):
        text = "".join(o.get("text", "") for o in cell.get("outputs", []) if o.get("output_type") == "stream")
        if any(b in text for b in BANNERS):
            found.append(f"cell {i}: prints Open3D's WebVisualizer banner")
    return found


def add_plotly_html(nb) -> int:
    """Give every plotly output the HTML of its figure (plotly.js inline in the first); returns how many."""
    n = 0
    for cell in nb.cells:
        for output in cell.get("outputs", []):
            data = output.get("data", {})
            if PLOTLY_MIME not in data or "text/html" in data:
                continue
            fig = data[PLOTLY_MIME]
            data["text/html"] = pio.to_html(fig, include_plotlyjs=(n == 0), full_html=False,
                                            default_height=f"{RENDERER_DEFAULT_HEIGHT_PX}px", default_width="100%")
            n += 1
    return n


def export_html(nb, target: Path) -> Path:
    exporter = HTMLExporter(template_name="lab")
    exporter.mathjax_url = ""  # offline: no CDN
    exporter.require_js_url = ""
    body, _ = exporter.from_notebook_node(nb)
    target.write_text(body, encoding="utf-8")
    return target


class Browser:
    """Headless Chromium driven over the DevTools protocol (one page)."""

    def __init__(self, chromium: str, width: int, height: int):
        self.profile = tempfile.mkdtemp(prefix="chromium-")
        log = Path(self.profile) / "stderr.log"  # a file, not a pipe: Chromium keeps logging
        with open(log, "w") as err:
            self.proc = subprocess.Popen(
                [chromium, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars", "--no-first-run",
                 "--remote-debugging-port=0", f"--user-data-dir={self.profile}", "about:blank"],
                stdout=subprocess.DEVNULL, stderr=err)
        port = None
        for _ in range(600):  # "DevTools listening on ws://127.0.0.1:PORT/devtools/browser/..."
            text = log.read_text(errors="replace")
            if "DevTools listening on ws://127.0.0.1:" in text:
                port = int(text.split("DevTools listening on ws://127.0.0.1:")[1].split("/")[0])
                break
            if self.proc.poll() is not None:
                break
            time.sleep(0.1)
        if port is None:
            raise RuntimeError(f"{chromium} did not start its DevTools endpoint: {log.read_text()[-500:]}")
        targets = json.loads(urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=30).read())
        page = next(t for t in targets if t["type"] == "page")
        self.ws = websocket.create_connection(page["webSocketDebuggerUrl"], timeout=120, suppress_origin=True)
        self.next_id, self.width = 0, width
        self.call("Page.enable")
        self.call("Emulation.setDeviceMetricsOverride", width=width, height=height, deviceScaleFactor=1,
                  mobile=False)

    def call(self, method: str, **params):
        self.next_id += 1
        self.ws.send(json.dumps({"id": self.next_id, "method": method, "params": params}))
        while True:
            msg = json.loads(self.ws.recv())
            if msg.get("id") == self.next_id:
                if "error" in msg:
                    raise RuntimeError(f"{method}: {msg['error']}")
                return msg.get("result", {})

    def open(self, url: str, *, settle_s: float) -> None:
        self.call("Page.navigate", url=url)
        deadline = time.time() + 120
        while time.time() < deadline:
            if self.evaluate("document.readyState") == "complete":
                break
            time.sleep(0.5)
        time.sleep(settle_s)

    def evaluate(self, expression: str):
        return self.call("Runtime.evaluate", expression=expression, returnByValue=True)["result"].get("value")

    def screenshot(self, *, full_page: bool) -> Image.Image:
        params = {"format": "png"}
        if full_page:
            height = int(self.evaluate("document.documentElement.scrollHeight"))
            width = int(self.evaluate("document.documentElement.scrollWidth"))
            params.update(captureBeyondViewport=True, clip={"x": 0, "y": 0, "width": width, "height": height,
                                                            "scale": 1})
        png = base64.b64decode(self.call("Page.captureScreenshot", **params)["data"])
        return Image.open(io.BytesIO(png))

    def close(self) -> None:
        self.ws.close()
        self.proc.terminate()
        self.proc.wait(timeout=30)
        shutil.rmtree(self.profile, ignore_errors=True)


def save_parts(image: Image.Image, stem: Path) -> list[Path]:
    """``stem.png`` and ``stem_NN.png`` parts of at most PART_PX rows."""
    image.save(stem.with_suffix(".png"))
    parts = []
    for k, top in enumerate(range(0, image.height, PART_PX)):
        part = stem.with_name(f"{stem.name}_{k:02d}.png")
        image.crop((0, top, image.width, min(top + PART_PX, image.height))).save(part)
        parts.append(part)
    return parts


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def lab_screenshot(browser: Browser, executed: Path, out: Path, *, lab_config: str, settle_s: float,
                   height: int) -> list[str]:
    """Open ``executed`` in JupyterLab with these lab settings; ``OUT/lab_<name>.png``; the findings.

    The user's own Jupyter settings (``~/.jupyter``) are left out: a fresh configuration and runtime
    folder, then ``lab_config`` (a folder with ``labconfig/page_config.json``; '' for none).
    """
    port, token = _free_port(), "notebook-screenshots"
    home = Path(tempfile.mkdtemp(prefix="jupyter-"))
    env = {**os.environ, "JUPYTER_CONFIG_DIR": str(home / "config"), "JUPYTER_RUNTIME_DIR": str(home / "runtime")}
    env.pop("JUPYTER_CONFIG_PATH", None)
    # the fresh profile answers JupyterLab's one-time "notified about Jupyter news?" prompt (no)
    answer = home / "config" / "lab" / "user-settings" / "@jupyterlab" / "apputils-extension"
    answer.mkdir(parents=True)
    (answer / "notification.jupyterlab-settings").write_text('{"fetchNews": "false"}\n')
    if lab_config:
        env.update(JUPYTER_CONFIG_PATH=str(Path(lab_config).resolve()), OPEN3D_DISABLE_WEB_VISUALIZER="true")
    lab = subprocess.Popen([sys.executable, "-m", "jupyterlab", "--no-browser", f"--port={port}",
                            f"--ServerApp.root_dir={out}", f"--IdentityProvider.token={token}",
                            "--ServerApp.allow_root=True"], env=env, stdout=subprocess.DEVNULL,
                           stderr=subprocess.DEVNULL)
    try:
        url = f"http://127.0.0.1:{port}/lab/tree/{executed.name}?token={token}&reset"
        for _ in range(120):
            try:
                urllib.request.urlopen(f"http://127.0.0.1:{port}/api/status?token={token}", timeout=5)
                break
            except OSError:
                time.sleep(1)
        browser.call("Emulation.setDeviceMetricsOverride", width=browser.width, height=height, deviceScaleFactor=1,
                     mobile=False)
        browser.open(url, settle_s=settle_s)
        dialogs = browser.evaluate("Array.from(document.querySelectorAll('.jp-Dialog-header'))"
                                   ".map(e => e.textContent.trim())") or []
        browser.screenshot(full_page=False).save(out / f"lab_{executed.stem}.png")
        # then the notebook scrolled down a window at a time (JupyterLab draws the cells in view only)
        scroller = "document.querySelector('.jp-NotebookPanel .jp-WindowedPanel-outer')"
        if browser.evaluate(f"{scroller} !== null"):
            step = max(int(browser.evaluate(f"{scroller}.clientHeight")) - 80, 200)
            for k in range(1, 40):  # the panel's height grows as cells are drawn: read it again each time
                top = int(browser.evaluate(f"{scroller}.scrollTop"))
                if top + step + 80 >= int(browser.evaluate(f"{scroller}.scrollHeight")):
                    break
                browser.evaluate(f"{scroller}.scrollTop = {top + step}")
                time.sleep(3.0)
                browser.screenshot(full_page=False).save(out / f"lab_{executed.stem}_{k:02d}.png")
        browser.call("Emulation.setDeviceMetricsOverride", width=browser.width, height=900, deviceScaleFactor=1,
                     mobile=False)
        return [f"JupyterLab shows a dialog: {title!r}" for title in dialogs]
    finally:
        lab.terminate()
        lab.wait(timeout=30)
        shutil.rmtree(home, ignore_errors=True)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("notebooks", nargs="+", type=Path)
    ap.add_argument("--out", type=Path, default=ROOT / "runs" / "screenshots")
    ap.add_argument("-p", "--parameter", nargs=2, action="append", default=[], metavar=("NAME", "VALUE"),
                    help="a notebook parameter (value read as YAML), for every notebook given")
    ap.add_argument("--no-execute", action="store_true",
                    help="the notebooks given already hold their outputs: copy them into OUT, run nothing")
    ap.add_argument("--width", type=int, default=1280, help="page width, px")
    ap.add_argument("--lab", action="store_true", help="also screenshot the notebook open in JupyterLab")
    ap.add_argument("--lab-config", default=str(LAB_CONFIG),
                    help="lab settings folder for --lab (default notebooks/.jupyter; '' for JupyterLab's defaults)")
    ap.add_argument("--lab-height", type=int, default=1600, help="JupyterLab window height, px")
    ap.add_argument("--settle", type=float, default=30.0, help="seconds JupyterLab gets to draw the page")
    ap.add_argument("--chromium", default=shutil.which("chromium") or shutil.which("chromium-browser"))
    args = ap.parse_args(argv)
    if not args.chromium:
        ap.error("no chromium found: apt-get install -y chromium, or --chromium PATH")
    parameters = {name: yaml.safe_load(value) for name, value in args.parameter}
    args.out.mkdir(parents=True, exist_ok=True)
    out = args.out.resolve()
    findings = []
    browser = Browser(args.chromium, args.width, 900)
    try:
        for notebook in args.notebooks:
            if args.no_execute:
                executed = out / notebook.name
                if notebook.resolve() != executed:
                    shutil.copyfile(notebook, executed)
            else:
                executed = execute(notebook.resolve(), out, parameters)
            nb = nbformat.read(executed, as_version=4)
            findings += [f"{notebook.name}: {f}" for f in banner_findings(nb)]
            n_figures = add_plotly_html(nb)
            html = export_html(nb, out / f"{notebook.stem}.html")
            browser.open(html.as_uri(), settle_s=3.0)
            parts = save_parts(browser.screenshot(full_page=True), out / notebook.stem)
            print(f"{notebook.name}: {n_figures} figure(s), {html} -> {len(parts)} part(s) {parts[0].name} ...")
            if args.lab:
                findings += [f"{notebook.name}: {f}" for f in lab_screenshot(
                    browser, executed, out, lab_config=args.lab_config, settle_s=args.settle, height=args.lab_height)]
                print(f"{notebook.name}: JupyterLab page -> {out / f'lab_{executed.stem}.png'}")
    finally:
        browser.close()
    for line in findings:
        print(f"finding: {line}", file=sys.stderr)
    return 1 if findings else 0


if __name__ == "__main__":
    sys.exit(main())
