"""The HTML report in a real headless Chromium (Debian's chromium + chromium-driver, driven
by selenium): it loads with no console errors, every image resolves, the step viewer
works, and a screenshot is written."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from compassnav.config import load_config
from compassnav.eval.config import EvalConfig
from compassnav.eval.report import write_report
from compassnav.eval.run import run_eval

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
DRIVER = shutil.which("chromedriver")


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("report") / "run"
    cfg = load_config(EvalConfig, None, ["sim.camera.width=160", "sim.camera.height=120", "rules.max_decisions=6"])
    run_eval(cfg, 2, out, progress=False)
    return out


def test_report_is_one_self_contained_page(run_dir: Path) -> None:
    page = write_report(run_dir)
    text = page.read_text(encoding="utf-8")
    assert page == run_dir / "report" / "index.html"
    assert "src=\"episodes/" not in text and "http://" not in text and "https://" not in text  # no outside references
    assert text.count("data:image/png;base64") >= 2 and text.count("data:image/gif;base64") >= 2
    data = json.loads(text.split('id="steps-data">', 1)[1].split("</script>", 1)[0])
    assert len(data) == 2 and all(ep["steps"] and ep["steps"][0]["frame"].startswith("data:image/jpeg") for ep in data.values())


def test_report_without_results_is_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="no results.json"):
        write_report(tmp_path)


@pytest.mark.skipif(CHROMIUM is None or DRIVER is None, reason="needs Debian's chromium and chromium-driver (make test installs them)")
def test_report_in_headless_chromium(run_dir: Path, tmp_path: Path) -> None:
    from selenium import webdriver as webdriver
    from selenium.webdriver.chrome.service import Service
    from selenium.webdriver.common.by import By

    page = write_report(run_dir)
    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--window-size=1280,2600"):
        opts.add_argument(arg)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(DRIVER), options=opts)
    try:
        driver.get(page.as_uri())
        assert driver.title == "CompassNav evaluation"
        images = driver.find_elements(By.TAG_NAME, "img")
        assert len(images) >= 5
        broken = driver.execute_script(
            "return Array.from(document.images).filter(i => i.style.display !== 'none')"
            ".filter(i => !i.complete || i.naturalWidth === 0).map(i => i.alt)")
        assert broken == []
        assert driver.find_element(By.ID, "explored").is_displayed()  # the step's explored map
        info = driver.find_element(By.ID, "info").text
        assert info.startswith("step 0 | chosen")
        driver.execute_script("const s=document.getElementById('step'); s.value=1; s.dispatchEvent(new Event('input'));")
        assert driver.find_element(By.ID, "info").text.startswith("step 1 |")
        errors = [e for e in driver.get_log("browser") if e["level"] in ("SEVERE", "ERROR")]
        assert errors == []
        shot = tmp_path / "report.png"
        assert driver.save_screenshot(str(shot)) and shot.stat().st_size > 10_000
        shutil.copy(shot, run_dir / "report" / "screenshot.png")
    finally:
        driver.quit()


@pytest.mark.skipif(CHROMIUM is None or DRIVER is None, reason="needs Debian's chromium and chromium-driver (make test installs them)")
def test_report_says_what_it_leaves_out_filters_episodes_and_shows_ground_truth(run_dir: Path, tmp_path: Path) -> None:
    """It silently showed only the first 48 episodes; STOP read "chosen -2"; candidates' distances were not shown."""
    from selenium import webdriver as webdriver
    from selenium.webdriver.chrome.service import Service
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import Select

    page = write_report(run_dir, max_episodes=1)
    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage"):
        opts.add_argument(arg)
    driver = webdriver.Chrome(service=Service(DRIVER), options=opts)
    try:
        driver.get(page.as_uri())
        assert "the first 1 of 2 episodes" in driver.find_element(By.ID, "shown").text
        assert "--max-episodes" in driver.find_element(By.ID, "shown").text
        rows = driver.find_elements(By.CSS_SELECTOR, "#cands tr")
        assert len(rows) >= 2 and "ground-truth distance" in rows[0].text
        assert any("(optimal)" in r.text for r in rows[1:])
        cards = driver.find_elements(By.CSS_SELECTOR, ".card")
        outcome = cards[0].get_attribute("data-outcome")
        others = [o.get_attribute("value") for o in Select(driver.find_element(By.ID, "outcome")).options]
        assert others == ["", outcome]
        Select(driver.find_element(By.ID, "outcome")).select_by_value(outcome)
        assert cards[0].is_displayed()
        last = driver.execute_script("const s=document.getElementById('step'); s.value=s.max; "
                                     "s.dispatchEvent(new Event('input')); return document.getElementById('info').textContent;")
        assert " chosen -" not in last  # STOP, escape and the default move are named, not numbered
    finally:
        driver.quit()
    page = write_report(run_dir)
    assert "all 2 episodes" in page.read_text(encoding="utf-8")
