"""scene.toml: every bad key is named, with what was expected; good scenes round-trip."""
from pathlib import Path

import pytest

from foldvision.scene import SceneError, dump_scene_toml, load_scene

# the copy shipped in sample_frames (../shared may not sit beside every checkout)
REAL = Path(__file__).resolve().parents[1] / "sample_frames" / "bendstiff_cantilever"


def write(tmp_path, text):
    (tmp_path / "scene.toml").write_text(text)
    return tmp_path


GOOD = 'kind = "fold"\n[camera]\nmm_per_px = 0.12\n'




def test_minimal_scene_and_defaults(tmp_path):
    s = load_scene(write(tmp_path, GOOD))
    assert s.kind == "fold" and s.camera.mm_per_px == 0.12
    assert "H" in s.want and s.sheet.l_eg_mm is None and s.sheet.l_eg_source == "unknown"


def test_l_eg_from_material(tmp_path):
    s = load_scene(write(tmp_path, GOOD + "[sheet]\nyoungs_modulus_Pa = 4.76e9\n"
                         "thickness_m = 40e-6\ndensity_kg_m3 = 1390\npoisson_ratio = 0.3\n"))
    assert s.sheet.l_eg_source == "material"
    assert s.sheet.l_eg_mm == pytest.approx(37.1, abs=0.05)


@pytest.mark.parametrize("text, match", [
    ('[camera]\nmm_per_px = 0.1\n', "kind is required"),
    ('kind = "fodl"\n[camera]\nmm_per_px = 0.1\n', "did you mean 'fold'"),
    ('kind = "fold"\n', r"\[camera\] mm_per_px is required"),
    ('kind = "fold"\n[camera]\nmm_per_px = "small"\n', r"mm_per_px must be a number"),
    ('kind = "fold"\n[camera]\nmm_per_px = -0.1\n', r"mm_per_px must be positive"),
    ('kind = "fold"\n[camera]\nmm_per_pix = 0.1\n', r"did you mean 'mm_per_px'"),
    ('kind = "fold"\n[camera]\nmm_per_px = 0.1\n[shet]\nl_eg_mm = 3\n', r"did you mean 'sheet'"),
    ('kind = "unfold"\n[camera]\nmm_per_px = 0.1\n', r"fps is required"),
    (GOOD + '[sheet]\nthickness_m = 4e-5\n', r"also needs youngs_modulus_Pa, density_kg_m3"),
    (GOOD + '[sheet]\npoisson_ratio = 0.7\n', r"poisson_ratio must lie in"),
    (GOOD + '[outputs]\nwant = ["H", "speed"]\n', r"'speed' is not an output of a fold scene"),
    (GOOD + '[sheet]\nl_eg_mm = 50.0\nyoungs_modulus_Pa = 4.76e9\nthickness_m = 40e-6\n'
            'density_kg_m3 = 1390\n', r"disagrees with the material"),
    ('kind = "fold"\n[camera\n', r"not valid TOML"),
])
def test_bad_scenes_name_the_key(tmp_path, text, match):
    with pytest.raises(SceneError, match=match) as err:
        load_scene(write(tmp_path, text))
    assert "scene.toml" in str(err.value)


def test_missing_scene_file(tmp_path):
    with pytest.raises(SceneError, match="no scene.toml"):
        load_scene(tmp_path)


def test_real_cantilever_scene_parses():
    s = load_scene(REAL)
    assert s.kind == "cantilever" and s.clamp.side == "left"
    assert s.sheet.areal_weight_N_m2 == 13.6 and s.camera.mm_per_px == 0.1101


def test_dump_round_trip(tmp_path):
    doc = {"kind": "unfold", "frames": "*.png",
           "camera": {"mm_per_px": 0.05, "fps": 1069.0},
           "sheet": {"l_eg_mm": 22.0}, "outputs": {"want": ["tip", "speed"]},
           "meta": {"made_by": 'foldvision synth "x"'}}
    s = load_scene(write(tmp_path, dump_scene_toml(doc, comment="made for a test")))
    assert s.camera.fps == 1069.0 and s.want == ("tip", "speed") and s.sheet.l_eg_mm == 22.0
    assert s.meta["made_by"] == 'foldvision synth "x"'
