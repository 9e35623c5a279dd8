"""``aerial-ldp report`` through click's CliRunner."""

from click.testing import CliRunner

from aerial_ldp.cli.main import cli
from aerial_ldp.georef import GeorefOptions, georef_batch
from tests.georef.scene import MATCHER, make_scene


def test_cli_report_writes_the_page_and_prints_its_path(tmp_path):
    s = make_scene(tmp_path / "scene", n_frames=2)
    georef_batch(s.frames, landmarks=s.landmarks, camera=s.camera, nav=s.nav,
                 out_dir=tmp_path / "out", dem=s.dem, progress=False,
                 options=GeorefOptions(matcher=MATCHER))
    result = CliRunner().invoke(cli, ["report", str(tmp_path / "out")])
    assert result.exit_code == 0, result.output
    page = tmp_path / "out" / "report.html"
    assert result.output.strip() == str(page)
    text = page.read_text()
    assert "id='frame-frame_000'" in text and "id='frame-frame_001'" in text


def test_cli_report_without_a_manifest_says_what_to_run(tmp_path):
    result = CliRunner().invoke(cli, ["report", str(tmp_path)])
    assert result.exit_code == 1 and "aerial-ldp georef" in result.output
