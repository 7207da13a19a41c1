"""`pendubot reproduce` on a test-only subset of claims; the page rendered in headless Chromium."""

import json
import os
import re
import shutil
import subprocess
import sys

import pytest

from pendubot.cli import main
from pendubot.reproduce import reproduce
from pendubot.studies.claims import CLAIMS, STARTS, Medians, median_interval, order

KEYS = {
    "id",
    "section",
    "quote",
    "metric",
    "report_value",
    "project_value",
    "verdict",
    "reason",
    "verdict_text",
    "starts",
    "start_verdicts",
    "agreeing_starts",
    "borderline",
    "numbers",
    "variants",
}
SUBSET = ("c6.1-equal", "c6.7-mpc2-5ms", "c5.3-drop-phid")


@pytest.fixture(scope="module")
def page(tmp_path_factory):
    out = tmp_path_factory.mktemp("repro")
    summary = reproduce(out, quick=True, only=SUBSET)
    return out, summary


@pytest.mark.slow
def test_claims_json_and_page(page):
    out, summary = page
    data = json.loads((out / "claims.json").read_text())
    assert sorted(c["id"] for c in data["claims"]) == sorted(SUBSET) and summary["claims"] == 3
    for c in data["claims"]:
        assert KEYS <= set(c) and c["verdict"] in ("reproduced", "partly", "not reproduced") and c["project_value"]
        # judged over the quick ensemble: every measure with its value per start, the spread beside it
        assert c["starts"] == STARTS[True][0] == len(c["start_verdicts"]) and data["starts"] == STARTS[True][0]
        assert c["agreeing_starts"] == c["start_verdicts"].count(c["verdict"])
        assert c["borderline"] == (c["agreeing_starts"] < c["starts"])
        if not c["borderline"]:
            assert c["verdict_text"] == c["verdict"]
        elif c["agreeing_starts"]:
            assert c["verdict_text"] == f"{c['verdict']} (borderline: {c['agreeing_starts']} of {c['starts']} starts)"
        else:
            assert c["verdict_text"] == f"{c['verdict']} (a tie of the ensemble: no start alone gives it, {c['starts']} starts)"
        spreads = [v for v in c["numbers"].values() if isinstance(v, dict)]
        assert spreads and all(set(v) == {"value", "min", "max", "starts"} and len(v["starts"]) == c["starts"] for v in spreads)
    # the report's MPC-2 at 5 ms is measurably worse than MPC-1
    verdicts = {c["id"]: c["verdict"] for c in data["claims"]}
    assert verdicts["c6.7-mpc2-5ms"] == "reproduced"
    # eq. 5.3 without J2 phid is unstable at eps = 0.05 (linearised cascade and the Fig. 6.1 run)
    assert verdicts["c5.3-drop-phid"] == "not reproduced"
    text = (out / "index.html").read_text()
    assert "http://" not in text and "https://" not in text and "src='data:image/png;base64," in text


def test_every_claim_has_a_quote_metric_and_report_value():
    assert len(CLAIMS) >= 15 and len({c.id for c in CLAIMS}) == len(CLAIMS)
    for c in CLAIMS:
        assert c.quote and c.metric and c.report_value and c.section


def test_median_interval_is_the_distribution_free_one_of_at_least_90_percent():
    # 9 starts: the 2nd and 8th ordered values (coverage 1 - 2 * 10 / 512 = 96 %); 3 or 5: min and max
    assert median_interval([9, 1, 8, 2, 7, 3, 6, 4, 5]) == (2.0, 8.0)
    assert median_interval([3.0, 1.0, 2.0]) == (1.0, 3.0)
    assert median_interval([5, 1, 4, 2, 3]) == (1.0, 5.0)
    assert median_interval([0.5]) == (0.5, 0.5)
    assert median_interval([1.0, float("inf"), 2.0]) == (1.0, float("inf"))


def test_order_is_a_tie_when_the_intervals_overlap():
    x = Medians({"a": 1.0, "b": 2.0, "c": 1.5}, {"a": (0.9, 1.2), "b": (1.3, 2.5), "c": (1.1, 1.9)})
    assert order(x, "a", "b") == -1 and order(x, "b", "a") == 1
    assert order(x, "a", "c") == 0 and order(x, "c", "b") == 0
    one_start = Medians({"a": 1.0, "b": 2.0})
    assert order(one_start, "a", "b") == -1 and order(one_start, "a", "a") == 0


def test_unknown_claim_is_a_one_line_error(capsys, tmp_path):
    assert main(["reproduce", "--only", "c9.9", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert "--only: unknown claim 'c9.9'" in err and err.count("\n") == 1
    assert not (tmp_path / "x").exists()


CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--no-first-run",
    "--disable-sync",
]


@pytest.mark.slow
def test_page_renders_in_headless_chromium_with_every_image_loaded(page, tmp_path):
    chromium = shutil.which("chromium")
    if chromium is None:
        pytest.skip("chromium is not installed (scripts/ci-apt-repro.sh installs it)")
    out, _ = page
    html = (out / "index.html").read_text()
    n_images = len(re.findall(r"<img ", html))
    assert n_images >= 2
    profile = tmp_path / "profile"
    dom = subprocess.run(
        [
            chromium,
            *CHROMIUM_FLAGS,
            f"--user-data-dir={profile}",
            "--virtual-time-budget=10000",
            "--dump-dom",
            (out / "index.html").as_uri(),
        ],
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    ).stdout
    # the page's own script marks the body once every img is complete with naturalWidth > 0
    assert 'data-images-loaded="yes"' in dom, dom[:300]
    assert f'data-image-count="{n_images}"' in dom


#: Two numerics settings: this CPU's own kernels, and those of a CPU without AVX-512 (OpenBLAS's Haswell kernels,
#: numpy's AVX2 loops) whose libm takes no FMA variants. These change the last bits of every run on any x86-64
#: CPU with FMA; they must be set before the process starts (the Dask workers inherit them).
NUMERICS = {
    "native": {},
    "haswell-no-fma": {
        "OPENBLAS_CORETYPE": "Haswell",
        "NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR",
        "GLIBC_TUNABLES": "glibc.cpu.hwcaps=-AVX2,-FMA,-AVX512F",
    },
}
#: An amplitude ratio and a balanced/lost outcome whose single-start verdicts differed between an AVX-512 machine
#: and an AVX2 one, and an excursion ratio.
NUMERICS_SUBSET = ("c6.4-nlc-heavy", "c6.6-ffgain", "c6.1-equal")


@pytest.mark.slow
@pytest.mark.timeout(3600)
def test_verdicts_agree_under_another_cpus_numerics(tmp_path):
    results = {}
    for name, extra in NUMERICS.items():
        env = {k: v for k, v in os.environ.items() if k not in NUMERICS["haswell-no-fma"]} | extra
        out = tmp_path / name
        args = [sys.executable, "-m", "pendubot.cli", "reproduce", "--quick", "--out", str(out)]
        subprocess.run(
            args + [a for c in NUMERICS_SUBSET for a in ("--only", c)], env=env, check=True, capture_output=True, text=True, timeout=1200
        )
        results[name] = {c["id"]: c for c in json.loads((out / "claims.json").read_text())["claims"]}
    native, other = results["native"], results["haswell-no-fma"]
    assert set(native) == set(other) == set(NUMERICS_SUBSET)

    def per_start(c):
        return [v["starts"] for _, v in sorted(c["numbers"].items())]

    # the second setting did change the arithmetic (some start's measure differs) ...
    assert any(per_start(native[i]) != per_start(other[i]) for i in NUMERICS_SUBSET)
    # ... and no verdict (the flip search's 3-start verdicts explain a verdict and are not compared)
    for i in NUMERICS_SUBSET:
        assert native[i]["verdict"] == other[i]["verdict"], (i, native[i]["project_value"], other[i]["project_value"])
