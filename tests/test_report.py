"""The HTML report: self-contained (every image embedded and decodable, nothing fetched), escaped,
and working in a real browser (headless Chromium: images decode, no request leaves the file, a
screenshot is saved)."""

import base64
import io
import json
import os
import re
import shutil
import subprocess

import numpy as np
import pytest
from PIL import Image

from pbrdf_fit.report import FIGURES, ReportInputs, render_report

from conftest import ROOT

SCREENSHOTS = ROOT / "reports" / "screenshots"


def _images(html):
    return re.findall(r'<img src="([^"]*)"', html)


def test_report_is_self_contained_and_every_figure_is_drawn(fast_run):
    out, summary = fast_run
    html = (out / "report.html").read_text(encoding="utf-8")
    assert summary["report"]["failed_figures"] == {}
    assert 'http-equiv="Content-Security-Policy"' in html and "default-src 'none'" in html
    # no reference to anything outside the file: every src/href is a data URI or an anchor
    refs = re.findall(r'(?:src|href)="([^"]*)"', html)
    assert refs and all(r.startswith(("data:image/png;base64,", "#")) for r in refs), \
        [r[:40] for r in refs if not r.startswith(("data:", "#"))]
    assert "<script" not in html and "@import" not in html and "url(" not in html
    imgs = _images(html)
    # the fast run has Mueller data and a posterior: every registered figure is drawn but the
    # HMC energy plot (its sampler is stretch; tests/test_report_posterior.py draws that one)
    drawn = set(re.findall(r'<figure id="fig-([a-z_0-9]+)"', html))
    assert drawn == set(FIGURES) - {"energy"}, drawn
    for uri in imgs:
        png = base64.b64decode(uri.split(",", 1)[1], validate=True)
        with Image.open(io.BytesIO(png)) as im:
            im.load()                              # decodes the whole image (raises if corrupt)
            assert im.format == "PNG" and min(im.size) >= 16
    for test in summary["suitability"]["tests"]:
        assert test["name"] in html
    # the run's scene is rendered, written and embedded
    assert summary["scenes"]["mirror"]["sphere_pixels"] > 0
    assert 'alt="mirror virtual_dhr"' in html and (out / "scenes" / "mirror" / "virtual_dhr.png").is_file()
    assert "Resolved configuration" in html and summary["name"] in html


def test_report_text_is_escaped(fast_run):
    out, _ = fast_run
    inputs = ReportInputs.from_run_folder(out)
    inputs.summary = dict(inputs.summary, export_error="<script>alert(1)</script> & <b>",
                          exported=None)
    html, info = render_report(inputs)
    assert "<script>alert(1)</script>" not in html
    assert "&lt;script&gt;alert(1)&lt;/script&gt; &amp; &lt;b&gt;" in html
    assert info["failed"] == {}


def test_report_says_whether_the_map_is_the_mode(fast_run):
    """The run's own check (a posterior draw against the MAP, in the MAP objective) is in the
    report, and a MAP short of a feasible draw is said in amber, with the draw."""
    out, summary = fast_run
    check = summary["map_mode_check"]
    assert check["mode"] and check["checked"] > 0
    html = (out / "report.html").read_text(encoding="utf-8")
    assert "the MAP is the mode (within 1 nat)" in html
    inputs = ReportInputs.from_run_folder(out)
    inputs.result.map["mode_check"] = dict(check, mode=False, gap_nats=73.25, step=812, walker=3)
    html, _ = render_report(inputs)
    assert ('class="verdict warn"><b>The MAP is not the mode: a feasible posterior draw (step 812, '
            'walker 3) is 73.25 nats higher') in html


def _chromium():
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    if os.environ.get("CI"):
        pytest.fail("CI: headless Chromium is required for the report test (.ci/run installs "
                    "Debian's chromium package)")
    pytest.skip("no Chromium on this machine (apt-get install chromium)")


_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
          "--disable-component-update", "--no-first-run", "--disable-sync", "--hide-scrollbars"]

_PROBE = """<script>
addEventListener('load', () => {
  const r = [...document.images].map(i => [i.complete, i.naturalWidth, i.naturalHeight]);
  const el = document.createElement('pre'); el.id = 'probe'; el.textContent = JSON.stringify(r);
  document.body.appendChild(el);
});
</script>"""


def _page_requests(netlog):
    """URLs the page asked for (initiator = the page's opaque file origin "null"); the browser's
    own background requests carry initiator "not an origin" and are not the report's doing."""
    d = json.loads(netlog.read_text())
    start = d["constants"]["logEventTypes"]["URL_REQUEST_START_JOB"]
    urls = set()
    for e in d["events"]:
        p = e.get("params") or {}
        if e["type"] == start and "url" in p and p.get("initiator") != "not an origin" \
                and not p["url"].startswith(("data:", "file:")):
            urls.add(p["url"])
    return sorted(urls)


def _browse(chromium, page, tmp_path, *extra):
    netlog = tmp_path / (page.stem + ".netlog.json")
    proc = subprocess.run([chromium, *_FLAGS, f"--log-net-log={netlog}", *extra, page.as_uri()],
                          capture_output=True, text=True, timeout=180)
    return proc, netlog


def test_report_in_headless_chromium(fast_run, tmp_path):
    chromium = _chromium()
    out, _ = fast_run
    report = out / "report.html"
    html = report.read_text(encoding="utf-8")
    n_img = len(_images(html))
    # 1. the report as written: screenshot, and no request leaves the file
    SCREENSHOTS.mkdir(parents=True, exist_ok=True)
    shot = SCREENSHOTS / "fast_diffuse_report.png"
    proc, netlog = _browse(chromium, report, tmp_path, f"--screenshot={shot}", "--window-size=1280,2400")
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert _page_requests(netlog) == []
    with Image.open(shot) as im:
        arr = np.asarray(im.convert("L"), dtype=float)
    assert im.size == (1280, 2400) and arr.std() > 10        # a rendered page, not a blank one
    # 2. every image decodes in the browser (a probe script in a copy whose policy allows it)
    probe = tmp_path / "probe.html"
    probe.write_text(html.replace("default-src 'none';", "default-src 'none'; script-src 'unsafe-inline';")
                     .replace("</body>", _PROBE + "</body>"), encoding="utf-8")
    proc, _ = _browse(chromium, probe, tmp_path, "--dump-dom", "--virtual-time-budget=10000")
    found = re.search(r'<pre id="probe">(.*?)</pre>', proc.stdout)
    assert found, proc.stdout[-500:]
    state = json.loads(found.group(1))
    assert len(state) == n_img > 5 and all(c and w >= 16 and h >= 16 for c, w, h in state), state
    # 3. the checks can fail: an outside image and style sheet are seen when the policy is removed
    leaky = tmp_path / "leaky.html"
    leaky.write_text(re.sub(r'<meta http-equiv="Content-Security-Policy"[^>]*>', "", html).replace(
        "<body>", '<body><img src="http://example.invalid/x.png">'
                  '<link rel="stylesheet" href="https://cdn.example.invalid/a.css">'), encoding="utf-8")
    proc, netlog = _browse(chromium, leaky, tmp_path, "--dump-dom", "--virtual-time-budget=3000")
    assert _page_requests(netlog) == ["http://example.invalid/x.png", "https://cdn.example.invalid/a.css"]
    # ... and the written report's policy blocks the same request
    guarded = tmp_path / "guarded.html"
    guarded.write_text(html.replace("<body>", '<body><img src="http://example.invalid/x.png">'),
                       encoding="utf-8")
    proc, netlog = _browse(chromium, guarded, tmp_path, "--dump-dom", "--virtual-time-budget=3000")
    assert _page_requests(netlog) == []


def test_plan_ranks_reachable_measurements_and_the_report_shows_them(fast_run, tmp_path, capsys):
    """``pbrdf-fit plan`` on the fast run (issue "Measurement planning"): every proposal is
    reachable by the instrument, the files are written, the targets' predicted sd never grows,
    and ``pbrdf-fit report`` adds the plan section with its figures; a laser line outside the
    material's range exits 2 naming the key; a MAP-only run plans from a Laplace approximation."""
    import csv

    from pbrdf_fit.cli import main
    from pbrdf_fit.fit import FitResult
    from pbrdf_fit.plan import CSV_COLUMNS, bistatic_angle_deg

    out, _ = fast_run
    run = tmp_path / "run"
    shutil.copytree(out, run)
    inst = tmp_path / "inst.yaml"
    inst.write_text("theta_i_deg: [0, 70]\ntheta_r_deg: [5, 75]\nout_of_plane: false\n"
                    "bistatic_gap_deg: 10\nlaser_lines_um: [0.6328, 1.06]\nstep_deg: 10\n")
    assert main(["plan", str(run), "--instrument", str(inst), "--n", "4"]) == 0
    assert "4 measurements ranked" in capsys.readouterr().out
    with open(run / "plan" / "plan.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["rank"] for r in rows] == ["1", "2", "3", "4"] and tuple(rows[0]) == CSV_COLUMNS
    for r in rows:
        ti, tr, ph = (float(r[k]) for k in ("theta_i_deg", "theta_r_deg", "phi_deg"))
        assert 0 <= ti <= 70 and 5 <= tr <= 75 and ph in (0.0, 180.0)
        assert bistatic_angle_deg(*np.deg2rad([ti, tr, ph])) >= 10 - 1e-9
        assert float(r["wavelength_um"]) in (0.6328, 1.06)
    assert len({(r["theta_i_deg"], r["theta_r_deg"], r["phi_deg"], r["wavelength_um"]) for r in rows}) == 4
    rec = json.loads((run / "plan" / "plan.json").read_text())
    assert rec["posterior_source"] == "posterior draws" and rec["n_candidates"] > 100
    assert 0 < rec["rows"][-1]["cumulative_gain"] <= 1
    assert all(t["sd_after"] <= t["sd"] * (1 + 1e-12) for t in rec["targets"])
    assert all(v.startswith("run data") for v in rec["noise"][0]["from"].values())
    for name in rec["figures"]:
        with Image.open(run / "plan" / name) as im:
            im.load()
            assert im.format == "PNG"
    assert main(["report", str(run)]) == 0
    html = (run / "report.html").read_text(encoding="utf-8")
    assert 'id="plan"' in html and "Measurement plan" in html
    assert html.count('alt="expected gain gain_') == len(rec["figures"]) == 2

    inst.write_text("laser_lines_um: [20.0]\n")
    assert main(["plan", str(run), "--instrument", str(inst)]) == 2
    err = capsys.readouterr().err
    assert "laser_lines_um" in err and "[20.0]" in err and str(inst) in err

    res = FitResult.load(run / "fit.nc")
    res.idata, res.sampling, res.convergence, res.ppc, res.draw_checks = None, None, None, None, None
    res.save(run / "fit.nc")
    assert main(["plan", str(run), "--n", "2"]) == 0
    assert "Laplace approximation" in capsys.readouterr().out
    assert json.loads((run / "plan" / "plan.json").read_text())["posterior_source"].startswith("Laplace")


def _png_of_uri(uri):
    return np.asarray(Image.open(io.BytesIO(base64.b64decode(uri.split(",", 1)[1]))).convert("RGB"))


def test_figures_are_cropped_like_savefig_tight_from_one_draw():
    """``to_data_uri`` crops one rendering to the tight bounding box: the same picture as
    ``savefig(bbox_inches="tight")`` (within a pixel of its size, nearly every pixel alike), a
    figure with margins to lose loses them, and content reaching outside the canvas (a legend
    placed beyond the axes) is kept whole, as savefig's tight box keeps it."""
    from matplotlib.figure import Figure

    from pbrdf_fit.report.figures import DPI, to_data_uri

    def picture(outside):
        fig = Figure(figsize=(6.0, 4.0))
        ax = fig.subplots()
        ax.plot([0, 1, 2], [1, 3, 2], label="a long legend label")
        ax.set_xlabel("θ (deg)")
        ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0) if outside else None)
        fig.subplots_adjust(left=0.3, right=0.9, top=0.7, bottom=0.3)   # outside: past the right edge
        return fig

    for outside in (False, True):
        ours = _png_of_uri(to_data_uri(picture(outside)))
        buf = io.BytesIO()
        picture(outside).savefig(buf, format="png", dpi=DPI, bbox_inches="tight")
        ref = np.asarray(Image.open(buf).convert("RGB"))
        assert abs(ours.shape[0] - ref.shape[0]) <= 1 and abs(ours.shape[1] - ref.shape[1]) <= 1
        h, w = min(ours.shape[0], ref.shape[0]), min(ours.shape[1], ref.shape[1])
        differ = np.abs(ours[:h, :w].astype(int) - ref[:h, :w]).sum(-1) > 60
        assert differ.mean() < 0.05, (outside, differ.mean())
        if not outside:   # margins cut: far smaller than the 480 × 320 px canvas
            assert ours.shape[0] < 0.75 * 4.0 * DPI and ours.shape[1] < 0.85 * 6.0 * DPI


def test_a_figures_prepare_runs_on_a_worker_and_its_failure_names_the_figure(monkeypatch):
    """``Figure.prepare`` computes on a worker thread (not the thread that draws) and hands its
    numbers to ``make``; a prepare that raises costs only its figure, named in ``failed``."""
    import threading

    from pbrdf_fit.report import html
    from pbrdf_fit.report.figures import Figure, _subplots

    threads = {}

    def prepare(inputs):
        threads["prepare"] = threading.current_thread().name
        return 42.0

    def make(inputs, value=None):
        threads["make"] = threading.current_thread().name
        fig, ax = _subplots(1, 1, figsize=(2, 2))
        ax.plot([0, 1], [0, value])
        return fig

    def broken(inputs):
        raise ValueError("no numbers today")

    monkeypatch.setattr(html, "FIGURES", {
        "good": Figure("S", "good", "c", make, prepare),
        "bad": Figure("S", "bad", "c", make, broken)})
    sections, seconds, failed = html._figures(object(), None)
    assert threads["prepare"].startswith("pbrdf-report") and threads["make"] == threading.current_thread().name
    assert [f["key"] for f in sections["S"]] == ["good"] and sections["S"][0]["uri"].startswith("data:image/png")
    assert failed == {"bad": "ValueError: no numbers today"} and set(seconds) == {"good", "bad"}
